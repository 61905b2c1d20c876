"""debspring against PyElastica on one problem, side by side (issue 6, item 3).

The problem: the poker card clamped at one end, released from rest out of the static
tip-load deflection of 1% of its length, 0.1 s of free motion, no gravity, no damping.
The reference is the linear Euler-Bernoulli modal superposition of
:mod:`benchmarks.modal_reference` (converged to 1e-6 of the tip deflection with 60 modes).

Error metric: ``max_t |tip_y(t) - ref(t)| / w0`` over 0 <= t <= 0.1 s, with w0 = 0.01 L the
initial tip deflection of the reference; each code's saved tip positions and velocities are
interpolated by cubic Hermite splines onto a common 10 us grid, so a code that saves seldom
is not flattered by evaluating the error only where it happens to be accurate.

Each code runs at the resolution and step that meet the tolerance in the least wall time,
chosen from the candidates below, and only its time-stepping loop is timed (not the setup,
not numba's compilation: a warm-up run compiles first).

Fair PyElastica setup (DESIGN.md sec. 6):

* The rod starts half an element behind the clamp: ``OneEndFixedBC`` holds node 0 and the
  director of element 0, so the clamp section is the middle of element 0, exactly as in
  debspring's :func:`~debspring.statics.clamped_beam`; the free length is L and the discrete
  bending converges at second order.
* It keeps the circular cross-section's rotary inertia (a round rod of the card's area) and
  sets only the bending stiffness to the card's EI. The card's true, thin-section rotary
  inertia would force dt ~ 1e-7 s (the shear-rotation cut-off sqrt(k G A / (rho I))).
* Its initial shape is the Euler-Bernoulli static shape laid out inextensibly (tangent angle
  w0'(s) integrated along the arclength), element 0 on the axis, directors along the chords,
  at rest; no dynamic relaxation, so no damping needs switching off.
* Position Verlet, PyElastica's default symplectic scheme, at the largest stable step.

Why PyElastica's error stalls near 1.1% (found here): the round section's rotary inertia
rho I_circ makes it a Rayleigh beam, whose mode n runs slow by about (r_g beta_n)^2 / 2 with
r_g^2 = I_circ / A; over 0.1 s that dephases modes 2 to 4, whose share of the tip motion
is 2.9%. The reference has no rotary inertia (nor the card, to 0.5%). Scaling the rod's
rotary inertia by ``rotary_scale`` lowers the plateau in proportion (0.5: about 0.55%) and
at 0.5 still runs at dt = 1e-6 s with 40 elements; at 0.25 it needs 7e-7 s. So the 1%
comparison uses ``rotary_scale=0.5`` (still ~100x the card's own), and a 2% comparison with
the unmodified circular section is reported beside it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
from numpy.typing import NDArray

from debspring import Card, NewtonOptions, make_integrator, simulate

from .modal_reference import ModalCantilever
from .problem import TIP_FRACTION, released_cantilever
from .timing import Timing

Array = NDArray[np.float64]

#: Simulated time, s.
DURATION = 0.1
#: Grid of the error metric, s.
ERROR_GRID_DT = 1e-5
#: Modes of the reference (tip converged to 1e-6 of w0).
REFERENCE_MODES = 60

#: debspring candidates: (integrator, nodes, dt in s). From a study of 3 integrators x
#: 20-100 nodes x dt 1e-4..2e-3 (benchmarks/README.md); the benchmark re-runs this grid.
DEBSPRING_CANDIDATES: tuple[tuple[str, int, float], ...] = tuple(
    (name, n, dt) for name in ("implicit-midpoint", "energy-midpoint", "bdf2")
    for n in (16, 20, 30, 40, 60) for dt in (5e-4, 4e-4, 1 / 3000, 2.5e-4, 2e-4))
#: The same, for ``--quick``.
DEBSPRING_QUICK: tuple[tuple[str, int, float], ...] = (
    ("implicit-midpoint", 20, 5e-4), ("implicit-midpoint", 40, 1 / 3000),
    ("energy-midpoint", 40, 1 / 3000))
#: PyElastica candidates: (elements, dt in s, rotary_scale). Larger steps diverge (dt = 1e-6
#: is at the stability limit for 20-40 elements; rotary_scale 0.25 diverges at 1e-6).
PYELASTICA_CANDIDATES: tuple[tuple[int, float, float], ...] = (
    (20, 1e-6, 1.0), (30, 1e-6, 1.0), (40, 1e-6, 0.5), (35, 1e-6, 0.5))
PYELASTICA_QUICK: tuple[tuple[int, float, float], ...] = ((20, 1e-6, 1.0), (35, 1e-6, 0.5))
#: Comparisons: (tolerance, PyElastica settings allowed; None = any). The issue's 1%, where
#: PyElastica may halve its rotary inertia, and DESIGN.md's fallback 2% with the round
#: section unmodified.
TOLERANCES: tuple[tuple[float, str | None], ...] = ((0.01, None), (0.02, "circular section"))


def reference(card: Card | None = None) -> ModalCantilever:
    """The modal-superposition reference of the benchmark card."""
    card = card or Card.poker()
    return ModalCantilever(card.length, card.EI, card.linear_density,
                           TIP_FRACTION * card.length, REFERENCE_MODES)


def tip_error(times: Array, tip: Array, tip_velocity: Array, ref: ModalCantilever,
              duration: float = DURATION) -> float:
    """max |tip(t) - ref(t)| / w0 on the common grid, the saved path interpolated by a cubic
    Hermite spline through the saved positions (m) and velocities (m/s) at ``times`` (s)."""
    grid = np.linspace(0.0, duration, int(round(duration / ERROR_GRID_DT)) + 1)
    path = scipy.interpolate.CubicHermiteSpline(times, tip, tip_velocity)(grid)
    return float(np.max(np.abs(path - ref.tip(grid))) / abs(ref.tip_deflection))


@dataclass(frozen=True)
class Run:
    """One code at one setting: its timed wall clock, the tip path and its error."""

    code: str
    setting: str
    resolution: int
    dt: float
    wall: Timing
    error: float
    times: Array = field(repr=False)
    tip: Array = field(repr=False)
    steps: int = 0

    @property
    def stable(self) -> bool:
        """False when the run diverged (non-finite or huge tip)."""
        return bool(np.isfinite(self.error)) and self.error < 1.0


# ---------------------------------------------------------------- debspring


def run_debspring(integrator: str, n_nodes: int, dt: float, ref: ModalCantilever,
                  repeats: int = 1) -> Run:
    """debspring's released cantilever; times :func:`debspring.simulate` only."""
    problem = released_cantilever(n_nodes)
    samples, traj = [], None
    for _ in range(repeats):
        integ = make_integrator(integrator, NewtonOptions())
        t0 = time.perf_counter()
        traj = simulate(problem.system, problem.state, DURATION, dt, integ, problem.constraints)
        samples.append(time.perf_counter() - t0)
    assert traj is not None
    tip, vel = traj.positions[:, -1, 1], traj.velocities[:, -1, 1]
    err = tip_error(traj.times, tip, vel, ref)
    return Run("debspring", integrator, n_nodes, dt, Timing.of(samples), err, traj.times, tip,
               len(traj.times) - 1)


# ---------------------------------------------------------------- PyElastica


def pyelastica_available() -> bool:
    """Whether PyElastica (``pip install .[bench]``) can be imported."""
    try:
        import elastica  # noqa: F401
    except ImportError:
        return False
    return True


def pyelastica_initial_shape(card: Card, n_elements: int, tip_load: float) -> tuple[float, Array, Array]:
    """Element length (m), node positions (3, n+1) in m and directors (3, 3, n) of the rod
    laid along the static Euler-Bernoulli shape, starting half an element behind the clamp.

    Element 0 (the clamp) lies on the x axis from -dl/2 to +dl/2; beyond it the tangent
    angle theta(s) = w0'(s) = P (2 L s - s^2) / (2 EI) is integrated along the arclength by
    8-point Gauss quadrature per element, so the elements keep their rest length.
    """
    length = card.length
    dl = length / (n_elements - 0.5)
    s = -0.5 * dl + dl * np.arange(n_elements + 1)
    g, wg = np.polynomial.legendre.leggauss(8)
    pos = np.zeros((3, n_elements + 1))
    pos[0, 0], pos[0, 1] = -0.5 * dl, 0.5 * dl
    for k in range(1, n_elements):
        a, b = s[k], s[k + 1]
        ss = 0.5 * (b - a) * g + 0.5 * (a + b)
        theta = tip_load * (2.0 * length * ss - ss**2) / (2.0 * card.EI)
        pos[0, k + 1] = pos[0, k] + 0.5 * (b - a) * np.sum(wg * np.cos(theta))
        pos[1, k + 1] = pos[1, k] + 0.5 * (b - a) * np.sum(wg * np.sin(theta))
    edges = np.diff(pos, axis=1)
    t = edges / np.linalg.norm(edges, axis=0)
    directors = np.zeros((3, 3, n_elements))
    directors[0] = np.stack([-t[1], t[0], np.zeros(n_elements)])  # d1: in-plane normal
    directors[1] = np.cross(t.T, directors[0].T).T                # d2 = d3 x d1 = +z
    directors[2] = t                                              # d3: tangent
    return dl, pos, directors


def run_pyelastica(n_elements: int, dt: float, ref: ModalCantilever, rotary_scale: float = 1.0,
                   repeats: int = 1, card: Card | None = None, duration: float = DURATION) -> Run:
    """PyElastica's released cantilever (see the module notes); times the stepping loop only.

    Parameters
    ----------
    n_elements : int
        Rod elements (n_elements + 1 nodes, the first element is the clamp).
    dt : float
        Position Verlet step, s.
    rotary_scale : float
        Factor on the circular section's mass second moment of inertia (1: unmodified).
    """
    import elastica as ea

    card = card or Card.poker()

    class Simulator(ea.BaseSystemCollection, ea.Constraints, ea.CallBacks):
        pass

    class TipRecorder(ea.CallBackBaseClass):
        def __init__(self, every: int, out: list) -> None:
            super().__init__()
            self.every, self.out = every, out

        def make_callback(self, system, time, current_step: int) -> None:
            if current_step % self.every == 0:
                self.out.append((float(time), float(system.position_collection[1, -1]),
                                 float(system.velocity_collection[1, -1])))

    n_steps = int(round(duration / dt))
    every = max(1, int(round(ERROR_GRID_DT / dt)))
    samples, record = [], []
    for _ in range(repeats):
        dl, pos, directors = pyelastica_initial_shape(card, n_elements, ref.tip_load)
        sim = Simulator()
        rod = ea.CosseratRod.straight_rod(
            n_elements, pos[:, 0].copy(), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
            card.length + 0.5 * dl, np.sqrt(card.area / np.pi), card.density,
            youngs_modulus=card.youngs_modulus,
            shear_modulus=card.youngs_modulus / (2.0 * (1.0 + card.poisson_ratio)),
            position=pos, directors=directors)
        # bending about d2 (= z) is the in-plane one; set both so the rod stays isotropic
        rod.bend_matrix[0, 0, :] = card.EI
        rod.bend_matrix[1, 1, :] = card.EI
        if rotary_scale != 1.0:
            rod.mass_second_moment_of_inertia[:] *= rotary_scale
            rod.inv_mass_second_moment_of_inertia[:] /= rotary_scale
        sim.append(rod)
        sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                                 constrained_director_idx=(0,))
        record = []  # PyElastica calls back once at t = 0 on finalize, then every step
        sim.collect_diagnostics(rod).using(TipRecorder, every=every, out=record)
        sim.finalize()
        stepper = ea.PositionVerlet()
        t, h = np.float64(0.0), np.float64(dt)
        t0 = time.perf_counter()
        for _ in range(n_steps):  # ea.integrate's loop without its tqdm bar and print
            t = stepper.step(sim, t, h)
        samples.append(time.perf_counter() - t0)
    data = np.array(record)
    if data[0, 0] > 0.0:
        data = np.vstack([[0.0, pos[1, -1], 0.0], data])
    with np.errstate(all="ignore"):
        err = tip_error(data[:, 0], data[:, 1], data[:, 2], ref, duration) \
            if np.all(np.isfinite(data)) else float("inf")
    setting = "circular section" if rotary_scale == 1.0 else f"rotary inertia x{rotary_scale:g}"
    return Run("PyElastica", setting, n_elements, dt, Timing.of(samples), err,
               data[:, 0], data[:, 1], n_steps)


def warm_up_pyelastica(ref: ModalCantilever) -> None:
    """Compile PyElastica's numba kernels (a few hundred steps) so no timing includes it."""
    run_pyelastica(10, 1e-6, ref, duration=2e-4)


# ---------------------------------------------------------------- the comparison


@dataclass(frozen=True)
class Comparison:
    """The fastest run of each code within ``tolerance`` and the wall-time ratio;
    ``pyelastica_setting`` names the only PyElastica setting allowed (None: any)."""

    tolerance: float
    debspring: Run | None
    pyelastica: Run | None
    pyelastica_setting: str | None = None

    @property
    def ratio(self) -> float:
        """PyElastica wall time over debspring's (-); NaN when either is missing."""
        if self.debspring is None or self.pyelastica is None:
            return float("nan")
        return self.pyelastica.wall.median / self.debspring.wall.median


def fastest_within(runs: Sequence[Run], tolerance: float) -> Run | None:
    """The run with the least wall time whose error is at most ``tolerance``."""
    ok = [r for r in runs if r.stable and r.error <= tolerance]
    return min(ok, key=lambda r: r.wall.median) if ok else None


def _fastest_few(runs: Sequence[Run], tolerance: float, count: int) -> list[Run]:
    ok = sorted((r for r in runs if r.stable and r.error <= tolerance), key=lambda r: r.wall.median)
    return ok[:count]


def _retime(pick: Run, ref: ModalCantilever, repeats: int) -> Run:
    """Run a screened setting again ``repeats`` times (PyElastica: at most 3)."""
    if pick.code == "debspring":
        return run_debspring(pick.setting, pick.resolution, pick.dt, ref, repeats)
    rot = 1.0 if pick.setting == "circular section" else float(pick.setting.rsplit("x", 1)[1])
    return run_pyelastica(pick.resolution, pick.dt, ref, rot, repeats=min(repeats, 3))


def run(quick: bool = False, repeats: int = 5,
        tolerances: Sequence[tuple[float, str | None]] = TOLERANCES) -> tuple[list[Comparison], list[Run]]:
    """Screen the candidates of both codes once, then re-time the three fastest debspring
    settings (PyElastica: the fastest; it takes seconds a run) within each tolerance
    ``repeats`` times (PyElastica: at most 3) and keep the best median.

    Returns the comparisons and every screening run (for the CSV and the chart).
    """
    ref = reference()
    screened: list[Run] = []
    for name, n, dt in (DEBSPRING_QUICK if quick else DEBSPRING_CANDIDATES):
        screened.append(run_debspring(name, n, dt, ref))
    have_pe = pyelastica_available()
    if have_pe:
        warm_up_pyelastica(ref)
        for n, dt, rot in (PYELASTICA_QUICK if quick else PYELASTICA_CANDIDATES):
            screened.append(run_pyelastica(n, dt, ref, rot))
    comparisons = []
    timed: dict[tuple, Run] = {}
    for tol, pe_setting in tolerances:
        best: dict[str, Run | None] = {}
        for code in ("debspring", "PyElastica"):
            pool = [r for r in screened if r.code == code and
                    (code == "debspring" or pe_setting is None or r.setting == pe_setting)]
            # one screening run is noisy: re-time the few fastest and keep the best median
            finalists = _fastest_few(pool, tol, 3 if code == "debspring" else 1)
            for pick in finalists:
                key = (pick.code, pick.setting, pick.resolution, pick.dt)
                if key not in timed:  # time each once even if it is a finalist twice
                    timed[key] = _retime(pick, ref, repeats)
            retimed = [timed[(p.code, p.setting, p.resolution, p.dt)] for p in finalists]
            best[code] = min(retimed, key=lambda r: r.wall.median) if retimed else None
        comparisons.append(Comparison(tol, best["debspring"], best["PyElastica"], pe_setting))
    return comparisons, screened

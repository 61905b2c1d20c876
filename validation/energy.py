"""Release energy: the energy stored in the buckled card and what each integrator does with it.

1. Stored energy of the buckled card, debspring (bending + stretching) against the FEM
   elastica and the closed form 8 EI K (E - (1 - m) K) / L (Timoshenko & Gere 1961, 2.7).
2. The card released from the buckled shape (both ends free, no gravity, no damping): total
   energy must stay at the stored energy; the history of each integrator shows which keep
   it (discrete-gradient midpoint: exactly; Verlet: bounded), which damp it (implicit Euler,
   BDF2) and which blow up (plain implicit midpoint with the stiff axial springs).
3. The card spring scene's conversion of stored energy into kinetic energy, when the scene
   module exists.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from debspring import INTEGRATORS, Card, ConvergenceError, State, System, buckle, make_integrator, simulate
from reference_fem import analytic, elastica

from reference_fem import vtk as ref_vtk

from . import plotting
from .results import Section
from .tolerances import Tolerances
from .vtk_output import PvdEntry, write_polyline, write_pvd

#: A run whose total energy passes this multiple of the stored energy has blown up; it is
#: stopped there (nothing physical can add energy to the free card).
BLOW_UP = 100.0


class _BlowUp(RuntimeError):
    """The released card's energy grew without bound."""


SETTINGS = {
    "quick": dict(n_nodes=51, end_ratios=(0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4), release_ratio=0.8,
                  implicit_dt=1e-4, periods=10, verlet_periods=10, verlet_fraction=0.8),
    "full": dict(n_nodes=51, end_ratios=(0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4),
                 release_ratio=0.8, implicit_dt=1e-4, periods=10, verlet_periods=10,
                 verlet_fraction=0.8),
}


def explicit_limit(card: Card, n_nodes: int) -> float:
    """dl sqrt(rho / E), s: the axial-wave crossing time of one edge, Verlet's step limit
    for the stiff axial springs (h < 2 / omega_max, omega_max = 2 c / dl)."""
    return card.length / (n_nodes - 1) * np.sqrt(card.density / card.youngs_modulus)


def release_run(card: Card, n_nodes: int, end_ratio: float, integrator: str, dt: float,
                duration: float, samples: int = 2000) -> dict:
    """Release the buckled card and record its energies; a Newton failure ends the run early
    (recorded in ``failed``) instead of raising."""
    eq = buckle(card, n_nodes, end_ratio)
    system = System(eq.beam)
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    n_steps = max(1, int(round(duration / dt)))
    save_every = max(1, n_steps // samples)
    scheme = make_integrator(integrator)
    saved_t, saved_k, saved_u = [0.0], [0.0], [eq.elastic_energy]
    failed = None

    def record(s: State) -> None:
        record.count += 1
        if record.count % save_every == 0:
            saved_t.append(s.t)
            saved_k.append(system.kinetic_energy(s.velocities))
            saved_u.append(eq.beam.energy(s.positions))
            if saved_k[-1] + saved_u[-1] > BLOW_UP * eq.elastic_energy:
                raise _BlowUp(f"energy blew up past {BLOW_UP:g} x stored at t = {s.t:.4g} s")
    record.count = 0
    t0 = time.perf_counter()
    try:
        simulate(system, state, duration, dt, scheme, save_every=n_steps, callback=record)
    except (ConvergenceError, _BlowUp) as err:
        failed = str(err)
    wall = time.perf_counter() - t0
    t, k, u = map(np.array, (saved_t, saved_k, saved_u))
    e0 = eq.elastic_energy
    return dict(integrator=integrator, dt=dt, times=t, kinetic=k, elastic=u, e0=e0,
                drift=float(np.max(np.abs(k + u - e0))) / e0, final=float((k[-1] + u[-1]) / e0 - 1),
                max_kinetic=float(np.max(k)) / e0, wall=wall, steps=record.count, failed=failed)


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with the energy comparisons at ``level``."""
    card = card or Card.poker()
    cfg = SETTINGS[level]
    n = cfg["n_nodes"]
    _stored(section, card, cfg, tolerances)
    period = 1.0 / analytic.beam_frequencies(card, "free", 1)[0]
    runs = []
    limit = explicit_limit(card, n)
    for name in tqdm(INTEGRATORS, desc="release", leave=False):
        if name == "verlet":
            dt, periods = cfg["verlet_fraction"] * limit, cfg["verlet_periods"]
        else:
            dt, periods = cfg["implicit_dt"], cfg["periods"]
        runs.append(release_run(card, n, cfg["release_ratio"], name, dt, periods * period))
    section.text.append(
        f"Released from end_ratio {cfg['release_ratio']} at {n} nodes, both ends free: the "
        f"total energy must stay at the stored energy. Implicit schemes step "
        f"{cfg['implicit_dt']:g} s for {cfg['periods']} periods of the first free-free mode "
        f"(T1 = {period * 1e3:.2f} ms); Verlet steps {cfg['verlet_fraction']:g} x dl sqrt(rho/E)"
        f" = {cfg['verlet_fraction'] * limit:.3g} s for {cfg['verlet_periods']} period(s), "
        "since its stable step is about 100 times smaller.")
    rows = [[r["integrator"], r["dt"], r["times"][-1] / period, r["steps"], r["drift"],
             r["final"], r["max_kinetic"], r["wall"], r["failed"] or ""] for r in runs]
    section.add_table("release_energy", "Released card: energy error relative to the stored "
                                        "energy, by integrator",
                      ["integrator", "dt_s", "periods_run", "steps", "max_rel_energy_error",
                       "final_rel_energy_change", "max_kinetic_over_stored", "wall_s",
                       "failure"], rows)
    em = next(r for r in runs if r["integrator"] == "energy-midpoint")
    ok = em["failed"] is None and em["times"][-1] >= 0.999 * cfg["periods"] * period
    section.checks.append(tolerances.check(
        "energy.max_energy_midpoint_drift",
        f"energy-midpoint, dt {em['dt']:g} s, {cfg['periods']} periods, {n} nodes",
        em["drift"] if ok else float("inf")))
    vr = next(r for r in runs if r["integrator"] == "verlet")
    section.checks.append(tolerances.check(
        "energy.max_verlet_energy_error",
        f"verlet, dt {vr['dt']:.3g} s ({cfg['verlet_fraction']:g} of its limit), "
        f"{cfg['verlet_periods']} period(s)", vr["drift"] if vr["failed"] is None else float("inf")))
    _history_figure(section, runs, period)
    _vtk(section, card, n, cfg, period)
    _scene(section, level)


def _stored(section: Section, card: Card, cfg: dict, tolerances: Tolerances) -> None:
    n = cfg["n_nodes"]
    rows, worst = [], (0.0, None)
    for r in cfg["end_ratios"]:
        eq = buckle(card, n, r)
        fem = elastica(card, r, n - 1)
        ref = analytic.elastica_solution(r).bending_energy(card)
        err = eq.elastic_energy / ref - 1.0
        rows.append([r, eq.bending_energy, eq.stretching_energy, eq.elastic_energy,
                     fem.bending_energy, ref, err, fem.bending_energy / ref - 1.0])
        if abs(err) > worst[0]:
            worst = (abs(err), r)
    section.add_table("stored_energy", f"Stored energy of the buckled card, {n} nodes (J)",
                      ["end_ratio", "U_bend_deb", "U_stretch_deb", "U_total_deb", "U_fem",
                       "U_analytic", "rel_err_deb", "rel_err_fem"], rows)
    section.checks.append(tolerances.check(
        "energy.max_stored_energy_rel_error",
        f"debspring {n} nodes bending + stretching vs closed form, worst over end_ratio "
        f"{cfg['end_ratios'][0]:g}..{cfg['end_ratios'][-1]:g} (at {worst[1]:g})", worst[0]))


def _history_figure(section: Section, runs: list[dict], period: float) -> None:
    fig, axes = plotting.new_figure(2, 1, width=6.0, height=4.4)
    ax = axes[0, 0]
    for r in runs:
        err = np.abs((r["kinetic"] + r["elastic"]) / r["e0"] - 1.0)
        label = f"{r['integrator']} (dt {r['dt']:.2g} s)" + (" failed" if r["failed"] else "")
        ax.semilogy(r["times"] / period, np.maximum(err, 1e-16), label=label, lw=0.9)
    ax.set_xlabel("t / T1")
    ax.set_ylabel("|E(t) / E_stored - 1|")
    ax.set_title("total energy after release")
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    em = next(r for r in runs if r["integrator"] == "energy-midpoint")
    ax.plot(em["times"] / period, em["kinetic"] / em["e0"], label="kinetic")
    ax.plot(em["times"] / period, em["elastic"] / em["e0"], label="elastic")
    ax.plot(em["times"] / period, (em["kinetic"] + em["elastic"]) / em["e0"], "k--", label="total")
    ax.set_xlim(0, min(2.0, em["times"][-1] / period))
    ax.set_xlabel("t / T1")
    ax.set_ylabel("energy / stored energy")
    ax.set_title("energy-midpoint: stored energy turned into motion")
    ax.legend(fontsize=7)
    path = plotting.save(fig, section.out_dir / "release_energy.png")
    section.add_figure(path, "Energy history after release for each integrator, and the "
                             "kinetic/elastic exchange.")


def _vtk(section: Section, card: Card, n: int, cfg: dict, period: float) -> None:
    """The release (energy-midpoint, one period, 40 frames) as a time series for ParaView,
    with the FEM and closed-form elastica it starts from at t = 0."""
    eq = buckle(card, n, cfg["release_ratio"])
    system = System(eq.beam)
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    steps = int(round(period / cfg["implicit_dt"]))
    tr = simulate(system, state, steps * cfg["implicit_dt"], cfg["implicit_dt"],
                  make_integrator("energy-midpoint"), save_every=max(1, steps // 40))
    vtk_dir = section.out_dir / "vtk" / "release"
    entries = []
    for k, t in enumerate(tr.times):
        path = write_polyline(vtk_dir / f"debspring_{k:03d}.vtu", tr.positions[k],
                              {"velocity": np.column_stack([tr.velocities[k],
                                                            np.zeros(len(tr.velocities[k]))]),
                               "arclength": eq.beam.arclength})
        entries.append(PvdEntry(path, float(t), 0, "debspring release"))
    fem = ref_vtk.save_elastica(vtk_dir / "fem_initial.vtu", elastica(card, cfg["release_ratio"], n - 1))
    ana = ref_vtk.save_elastica_shape(vtk_dir / "analytic_initial.vtu", card, cfg["release_ratio"])
    entries += [PvdEntry(fem, 0.0, 1, "FEM elastica (initial shape)"),
                PvdEntry(ana, 0.0, 2, "closed-form elastica (initial shape)")]
    section.vtk.append(write_pvd(section.out_dir / "vtk" / "release.pvd", entries))


def _scene(section: Section, level: str) -> None:
    """The card spring scene (:func:`debspring.spring.card_spring`, written concurrently with
    this package): for each card, the translational kinetic energy at ejection, 1/2 m v^2,
    against the work the hand put into it. Optional: whatever keeps it from running is
    reported as 'not available', never as a failure of this section. The quick level runs
    only a built-in scene named 'quick' or 'ci' (the default scene takes minutes)."""
    try:
        from debspring.scene import builtin_scenes
        from debspring.spring import card_spring
        names = builtin_scenes()
    except Exception as err:  # the module may not exist yet, or not import
        section.text.append(f"Card spring scene: not available ({type(err).__name__}: {err}); "
                            "the energy it turns into kinetic energy is not reported.")
        return
    wanted = [n for n in (("quick", "ci") if level == "quick" else ("default",)) if n in names]
    if not wanted:
        section.text.append(f"Card spring scene: not available at level {level!r} (built-in "
                            f"scenes: {', '.join(names) or 'none'}).")
        return
    t0 = time.perf_counter()
    try:
        result = card_spring(wanted[0], progress=False, render=False)
    except Exception as err:
        section.text.append(f"Card spring scene {wanted[0]!r}: not available, the run failed "
                            f"({type(err).__name__}: {err}).")
        return
    wall = time.perf_counter() - t0
    rows = []
    for c in result.cards:
        m = _card_mass(result)
        ke = 0.5 * m * c.ejection_speed**2 if c.ejection_speed is not None else float("nan")
        hand = c.budget.hand
        rows.append([c.index, c.face, c.ejection_speed, ke, hand,
                     ke / hand if hand > 0 else float("nan")])
    section.add_table("card_spring_energy", f"Card spring scene {wanted[0]!r} ({wall:.0f} s): "
                      "kinetic energy at ejection against the hand's work",
                      ["card", "face", "ejection_speed_m_s", "kinetic_at_ejection_J",
                       "hand_work_J", "kinetic_over_hand_work"], rows)
    section.text.append(f"Card spring scene {wanted[0]!r}: energy closure "
                        f"{result.energy_closure:.2e} of the hand's work.")


def _card_mass(result) -> float:
    """Mass of one card of a scene result, kg (from the scene's card, else the poker card)."""
    try:
        card = result.scene.card.card()
        return float(card.mass)
    except Exception:
        return float(Card.poker().mass)

"""The twisted card spring: one card as a 3-D plate (issue 15, item 4).

Phases (paper sec. 2.2), as the beam's scene (:mod:`debspring.spring.run`) with the plate
of :mod:`debspring.plate` in 3-D (x front, y up, z across the card):

I.   The card bends in the hand (:mod:`.phase_one`): fingers on the top edge, the thumb's
     PD push on the bottom edge, which turns about the card axis by ``hand.twist``.
II.  The hand lets go; the card straightens against the thumb, a frictionless plane
     normal to the card axis through the bottom edge that ends ``hand.thumb_tip`` in front
     of it (:mod:`.planes`: mass modification, plastic impacts), and slides off it. No
     stack is simulated behind the card (the frozen rest of the deck is the beam scene's:
     a plate scene needs ``deck.last_stack = "none"``).
III. Flight with gravity and quadratic drag; landing on the floor y = ground_height
     (offset by half the thickness) with exact Coulomb stick and slip in 3-D, stepped by
     ``model.landing_integrator`` from the first touch (its "invariant-euler", the beam's
     stretching in edge invariants, is implicit Euler here: see :func:`_plate_scheme`);
     rest once the kinetic energy stays below 1/2 M sleep_speed^2 for sleep_time while the
     card touches the floor.

The card's ejection speed and angle are its centre of mass's when it last let go of the
thumb (as the beam's), its twist there (:func:`.phase_one.twist_angle`) goes to
``result.extras["plate"]``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..constraints import Constraints
from ..errors import ConvergenceError
from ..forces import Gravity, ViscousDamping
from ..integrators import make_integrator
from ..scene import Scene
from ..spring.results import Budget, CardSummary, PhaseOne, SpringError, SpringResult
from ..spring.world import THUMB_DEPTH
from ..system import State, System
from .books import PlateBooks
from .hand import Drag3D, PlateFrame, plate_feed_forward
from .model import PlateModel
from .phase_one import MAX_HALVINGS, PlateBending, twist_angle
from .planes import Plane, PlaneContacts

Array = NDArray[np.float64]

#: Passes of the active set a step may take before it is accepted as unresolved.
MAX_PASSES = 12
#: Phase numbers of the frames (as the beam's: 1 held, 2 release, 3 flight, 0 at rest).
HELD, RELEASE, FLIGHT, REST = 1, 2, 3, 0


def check_plate_scene(scene: Scene) -> None:
    """ValueError naming the key where a plate scene asks for what the plate run lacks."""
    d, h = scene.deck, scene.hand
    if d.n_cards != 1:
        raise ValueError(f"deck.n_cards = {d.n_cards}: model.kind = 'plate' springs one card "
                         f"(plate-plate contact is not modelled); allowed: 1")
    if d.last_stack != "none" or d.stack != "card":
        raise ValueError(f"deck.last_stack = {d.last_stack!r}: the plate scene has nothing "
                         f"behind its card (no reserve card, no frozen stack); allowed: 'none'")
    if h.thumb_friction != 0.0:
        raise ValueError(f"hand.thumb_friction = {h.thumb_friction:g}: the plate's thumb is "
                         f"frictionless (the paper's phase II); allowed: 0")


def thumb_plane(frame: PlateFrame, thumb_tip: float, positions: Array) -> Plane:
    """The thumb's frictionless plane of phase II: normal to the card axis through the
    bottom edge's lowest point along it, ending ``thumb_tip`` (m) in front of that point
    and THUMB_DEPTH (m) below its surface; ``positions`` (N, 3) m, the card at release."""
    bottom = positions[frame.bottom]
    w = bottom @ frame.axis
    origin = bottom.mean(axis=0) + (w.min() - w.mean()) * frame.axis
    return Plane("thumb", origin, frame.axis, 0.0, 0.0, frame.front, thumb_tip, THUMB_DEPTH)


class PlateSpring:
    """A card spring run of a plate ``scene`` (``model.kind = "plate"``).

    Parameters
    ----------
    scene : Scene
    frame_callback : called with (time s, positions (1, N, 3) m, phases, faces) per frame
    wall_limit : wall-clock seconds after which the run stops and returns what it has
    """

    def __init__(self, scene: Scene, frame_callback=None, wall_limit: float | None = None) -> None:
        if wall_limit is not None and not wall_limit > 0.0:
            raise ValueError(f"wall_limit = {wall_limit!r} s: must be positive (or None, no limit)")
        check_plate_scene(scene)
        self.scene, self.frame_callback, self.wall_limit = scene, frame_callback, wall_limit
        card = scene.card.card()
        self.model = PlateModel(card, scene.model.nx, scene.model.ny)
        self.frame = PlateFrame(scene, self.model.mesh)
        fl = scene.flight
        self.gravity = Gravity((0.0, -fl.gravity, 0.0))
        self.drag = Drag3D(0.5 * fl.air_density * fl.drag_coefficient
                           * self.model.mesh.lumped_areas())
        self.books = PlateBooks(self.model, fl.gravity, fl.ground_height, self.drag)
        self.floor = Plane("ground", (0.0, fl.ground_height, 0.0), (0.0, 1.0, 0.0),
                           0.5 * scene.card.contact_thickness, fl.ground_friction)
        self.feed_forward = plate_feed_forward(scene, card.plate_rigidity * card.width,
                                               card.mass, self.frame.axis, self.frame.target)
        self.flying = make_integrator(scene.model.integrator, max_halvings=0)
        self.settling = make_integrator(_plate_scheme(scene.model.landing_integrator),
                                        max_halvings=0)
        self.flying_midpoint = scene.model.integrator == "energy-midpoint"
        self.stats = {"steps": 0, "unresolved": 0}
        self._check_floor()

    def _check_floor(self) -> None:
        low = float(self.frame.straight()[:, 1].min())
        fl = self.scene.flight
        if low <= fl.ground_height + self.floor.offset:
            raise ValueError(f"flight.ground_height = {fl.ground_height:g} m: the card in the "
                             f"hand reaches down to y = {low:.4g} m, into the ground")

    def run(self) -> SpringResult:
        """Run the scene; SpringError (with the partial result) when a phase fails."""
        wall0 = time.perf_counter()
        state, budget, phase_one = PlateBending(self).bend()
        self.summary = CardSummary(0, self.scene.deck.face(0), budget=budget)
        self.extras = {"nx": self.scene.model.nx, "ny": self.scene.model.ny,
                       "twist_deg": self.scene.hand.twist,
                       "twist_end_of_phase_one_deg": twist_angle(state.positions,
                                                                 self.model.mesh.nx,
                                                                 self.model.mesh.ny),
                       "twist_at_ejection_deg": None, "frozen_stack": "none"}
        self._frames: list = []
        self._energy: list = []
        self.max_pen = 0.0
        try:
            status, message = self._flight(state, budget, wall0)
        except (ConvergenceError, FloatingPointError, np.linalg.LinAlgError) as exc:
            raise SpringError(f"the plate run failed: {exc}", self.state.t, self._where(),
                              self._result(phase_one, "failed", str(exc))) from exc
        result = self._result(phase_one, status, message)
        result.wall_time = time.perf_counter() - wall0
        return result

    def _where(self) -> str:
        return {RELEASE: "phase II of card 0", FLIGHT: "phase III of card 0",
                REST: "every card at rest"}.get(self.phase, "phase I (bending)")

    def _system(self, damping: float) -> System:
        extra = [ViscousDamping(damping)] if damping > 0.0 else []
        return System(self.model, [self.gravity, self.drag, *extra])

    def _thumb(self, positions: Array) -> Plane:
        return thumb_plane(self.frame, self.scene.hand.thumb_tip, positions)

    def _flight(self, state: State, budget: Budget, wall0: float) -> tuple[str, str]:
        """Phases II and III: the main loop; (status, message)."""
        sc = self.scene
        self.state, self.phase, self.scheme = state, RELEASE, self.flying
        self.contacts = PlaneContacts(self.model.n_nodes, {"thumb": self._thumb(state.positions),
                                                           "ground": self.floor})
        self.system = self._system(sc.release.damping)
        self.summary.release_time = state.t
        self._quiet: float | None = None
        t_end = state.t + sc.flight.max_time
        self._record(force=True)
        while self.state.t < t_end - 1e-12 and self.phase != REST:
            if self.wall_limit is not None and time.perf_counter() - wall0 > self.wall_limit:
                return "stopped", (f"stopped at the wall-clock limit of {self.wall_limit:g} s "
                                   f"at t = {self.state.t:.4g} s, {self._where()}")
            dt = sc.release.dt if self.phase == RELEASE else sc.flight.dt
            self.state = self._step(self.state, dt, budget)
            self._events(budget)
            self._record(force=self.phase == REST)
        return "ok", ""

    def _step(self, state: State, dt: float, budget: Budget, depth: int = 0) -> State:
        """One accounted step with its contact passes, halved where Newton fails."""
        trial = self.contacts.copy()
        trial.begin_step()
        try:
            step, v_start, lost = self._passes(state, dt, trial)
        except ConvergenceError:
            if depth >= MAX_HALVINGS:
                raise
            mid = self._step(state, 0.5 * dt, budget, depth + 1)
            return self._step(mid, 0.5 * dt, budget, depth + 1)
        self.contacts = trial
        midpoint = self.scheme is self.flying and self.flying_midpoint
        self.books.account(budget, self.system, state, step.state, v_start, step.reaction, dt,
                           midpoint, contacts=trial, impact=lost)
        self.stats["steps"] += 1
        gap = self.floor.gap(step.state.positions)
        self.max_pen = max(self.max_pen, float(-gap.min()))
        return step.state

    def _passes(self, state: State, dt: float, contacts: PlaneContacts):
        """Repeat the step until the active set settles (MAX_PASSES at most)."""
        base = Constraints(self.model.n_nodes, 3)
        midpoint = self.scheme is self.flying and self.flying_midpoint
        for k in range(MAX_PASSES):
            v_start, lost = contacts.start_velocity(state.velocities, self.model.masses)
            cons = contacts.constraints(base, state.positions, v_start, dt, midpoint)
            step = self.scheme.advance(self.system, State(state.t, state.positions, v_start),
                                       dt, cons)
            if not contacts.update(step.state.positions, step.state.velocities, step.reaction,
                                   settle=k >= MAX_PASSES // 2):
                return step, v_start, lost
        self.stats["unresolved"] += 1
        return step, v_start, lost

    def _events(self, budget: Budget) -> None:
        """Leaving the thumb, landing, rest (module docstring)."""
        s, sc, q = self.summary, self.scene, self.state.positions
        m = self.model.masses
        if self.phase == RELEASE:
            if self.contacts.active("thumb").any():
                self._quiet = None
            elif self._quiet is None:
                self._quiet = self.state.t
                vc = m @ self.state.velocities / m.sum()
                s.ejection_speed = float(np.linalg.norm(vc))
                s.ejection_angle = float(np.degrees(np.arctan2(vc[1], vc[0])))
                s.leave_time = self.state.t
                self.extras["twist_at_ejection_deg"] = twist_angle(q, self.model.mesh.nx,
                                                                   self.model.mesh.ny)
                self.extras["ejection_velocity_m_s"] = vc.tolist()
            elif self.state.t - self._quiet >= sc.release.leave_time - 1e-12:
                self.phase, self._quiet = FLIGHT, None
                self.contacts.drop("thumb")
                self.system = self._system(sc.flight.damping)
        ground = self.contacts.active("ground")
        if s.first_ground_time is None and ground.any():
            s.first_ground_time, s.landed_on = self.state.t, "floor"
            s.first_ground_x = float(np.mean(q[ground, 0]))
            self.scheme = self.settling
        if self.phase == FLIGHT and s.first_ground_time is not None:
            self._sleep(budget, ground)

    def _sleep(self, budget: Budget, ground: NDArray[np.bool_]) -> None:
        fl, s = self.scene.flight, self.summary
        m = self.model.masses
        quiet = ground.any() and budget.kinetic < 0.5 * m.sum() * fl.sleep_speed**2
        if not quiet:
            self._quiet = None
            return
        if self._quiet is None:
            self._quiet = self.state.t
        elif self.state.t - self._quiet >= fl.sleep_time - 1e-12:
            q, v = self.state.positions, self.state.velocities
            s.rest_speed = float(np.sqrt(m @ np.einsum("na,na->n", v, v) / m.sum()))
            s.rest_time = self.state.t
            centre = m @ q / m.sum()
            s.rest_center = (float(centre[0]), float(centre[1]))
            chord = q[self.frame.top].mean(0) - q[self.frame.bottom].mean(0)
            s.rest_angle = float(np.degrees(np.arctan2(chord[1], chord[0])))
            self.extras["rest_center_3d_m"] = centre.tolist()
            self.state = State(self.state.t, q, np.zeros_like(v))
            self.books.settle(budget, self.state)
            self.phase = REST

    def _record(self, force: bool = False) -> None:
        """A frame every output.frame_interval (and ``force``d ones), and the books."""
        t = self.state.t
        b = self.summary.budget
        self._energy.append((t, [getattr(b, k) for k in SpringResult.ENERGY_COLUMNS]))
        last = self._frames[-1][0] if self._frames else -np.inf
        if force or t - last >= self.scene.output.frame_interval - 1e-12:
            self._frames.append((t, self.state.positions.copy(), self.phase))
            if self.frame_callback is not None:
                self.frame_callback(t, self.state.positions[None], [self.phase],
                                    [self.summary.face])

    def _result(self, phase_one: PhaseOne, status: str, message: str) -> SpringResult:
        frames = self._frames
        times = np.array([f[0] for f in frames])
        positions = np.array([f[1] for f in frames]).reshape(len(frames), 1, -1, 3)
        phases = np.array([[f[2]] for f in frames], dtype=int).reshape(len(frames), 1)
        energy = self._energy
        self.extras["model"] = "plate"
        self.extras["unresolved_passes"] = self.stats["unresolved"]
        return SpringResult(self.scene, times, positions, phases, [self.summary], phase_one,
                            np.array([e[0] for e in energy]),
                            np.array([e[1] for e in energy]).reshape(len(energy), -1),
                            max(self.max_pen, 0.0), 0.0, steps=self.stats["steps"],
                            status=status, message=message,
                            unresolved_steps=self.stats["unresolved"], phase=self._where(),
                            extras={"plate": self.extras})


def plate_spring(scene: Scene, out: str | Path | None = None, progress: bool | None = None,
                 render: bool | None = None, wall_limit: float | None = None) -> SpringResult:
    """Run a plate card spring scene (``model.kind = "plate"``).

    Parameters
    ----------
    scene : Scene
    out : directory for summary.json, energy.csv, phase_one.csv, figure1.png and the VTK
        series cards.pvd + frames/*.vtu of the card's surface (None: write nothing)
    progress : ignored (no progress bar for the plate run)
    render : write the animation ``cards.gif`` (or .mp4, ``output.video``) of the card's
        surface, the floor and the thumb (:mod:`.render`); None: the scene's
        ``output.render``; needs ``out``
    wall_limit : wall-clock seconds after which the run stops (status "stopped")

    Returns
    -------
    SpringResult
        ``extras["plate"]`` holds the mesh, the twist asked for, the card's twist at
        the end of phase I and at ejection, degrees, and (with ``out``) the animation's
        file name (None when not rendered).

    Raises
    ------
    ValueError
        For a scene the plate run cannot do, before anything runs.
    SpringError
        When the run fails mid-way; what was written stays.
    """
    from .output import PlateFrameWriter, write_plate_outputs
    if out is None:
        return PlateSpring(scene, wall_limit=wall_limit).run()
    from ..spring.output import check_writable
    path = check_writable(out)
    writer = PlateFrameWriter(path, PlateModel(scene.card.card(), scene.model.nx,
                                               scene.model.ny).mesh)
    sim = PlateSpring(scene, writer.write, wall_limit)
    try:
        result = sim.run()
    except SpringError as exc:
        writer.close()
        if exc.partial is not None:
            write_plate_outputs(exc.partial, path)
        raise
    writer.close()
    result.extras["plate"]["animation"] = None
    try:
        if render if render is not None else scene.output.render:
            from .render import render_plate_animation
            result.extras["plate"]["animation"] = render_plate_animation(result, path).name
    finally:
        write_plate_outputs(result, path)
    return result


def _plate_scheme(name: str) -> str:
    """The plate's integrator for the scene's ``landing_integrator`` ``name``: the beam's
    "invariant-euler" (:mod:`debspring.invariant_euler`) takes each edge's stretching in
    |e|^2; the plate's membrane (:mod:`.membrane`) has no such form here, so its steps are
    implicit Euler's, booked as :mod:`.books` does."""
    return "implicit-euler" if name == "invariant-euler" else name

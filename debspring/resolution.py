"""How far a scene's resolution is from the converged answer, and the coarsest one that is close enough.

A *study* runs card 1 of a scene alone (``deck.n_cards = 1``: behind it the rest of the
deck, the scene's ``deck.last_stack``) on two refinement ladders around the scene's own
resolution (N0 nodes, release and flight steps dt0):

* nodes N_k = (N0 - 1) 2^k + 1 (the node spacing dl halved per level) at dt0;
* steps dt0 / 2^j (release.dt and flight.dt together) at N0.

Each observable of :data:`OBSERVABLES` gets a Richardson analysis per ladder
(:mod:`debspring.richardson`); the estimated discretisation error of a run at (N_k, dt0/2^j)
is e_N(k) + e_dt(j), the two errors taken as additive (each ladder holds the other
resolution fixed, so its differences see only its own error). Card 1 in a deck has card 2
behind it; alone it has the reserve (``last_stack = "card"``, the default), a held card
as well, and ejects as it does in the deck (in the default scene to the bit);
against the frozen stack (``last_stack = "frozen"``) it ejects at another angle, and its
error is then taken to be card 1's alone.

Studies are cached as JSON, one file per physical scene (every parameter except the
resolution, the deck size, the faces and the output), in ``$DEBSPRING_CACHE`` or
``~/.cache/debspring`` (``$XDG_CACHE_HOME/debspring``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import checks, study_cache
from .study_cache import cache_directory  # noqa: F401  (the public name it had here)
from .richardson import Extrapolation, extrapolate
from .scene import Scene

#: Card-1 observables of a study (SI units; the angle in degrees, as in summary.json).
OBSERVABLES = ("phase1_end_load_N", "phase1_mid_deflection_m", "release_time_s",
               "ejection_speed_m_s", "ejection_angle_deg", "first_ground_time_s",
               "first_ground_x_m", "rest_x_m")
#: Bump when the study's definition changes: older cache files are then ignored.
STUDY_VERSION = 1
#: Node ladder levels around N0 (k in N_k = (N0 - 1) 2^k + 1) and step ladder levels j.
NODE_LEVELS = (-1, 0, 1, 2)
DT_LEVELS = (0, 1, 2)
#: Fewest nodes a ladder level may have: at 8 nodes the default card ends phase I straight
#: (mid-deflection 4e-6 m), a different solution, not a coarse approximation of the bow.
MIN_NODES = 11


def physical_key(scene: Scene) -> str:
    """Hash (16 hex digits) of every parameter that is not resolution, deck size or output."""
    d = scene.to_dict()
    for drop in ("name", "output"):
        d.pop(drop, None)
    d["model"].pop("n_nodes")
    d["release"].pop("dt")
    d["flight"].pop("dt")
    d["deck"].pop("n_cards")
    d["deck"].pop("faces")
    d["study_version"] = STUDY_VERSION
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def node_ladder(n0: int, levels: tuple[int, ...] = NODE_LEVELS) -> list[int]:
    """Node counts (N0 - 1) 2^k + 1 for the levels k that give whole counts >= MIN_NODES."""
    out = []
    for k in levels:
        m = (n0 - 1) * 2.0**k
        if m == int(m) and m + 1 >= MIN_NODES:
            out.append(int(m) + 1)
    return sorted(set(out))


def observables(result: Any) -> dict[str, float]:
    """Card 1's observables of a finished run (NaN where an event did not happen).

    phase1_end_load_N: the hand's push at the end of phase I, F_ff + K_p (d - d*) (the PD
    law of :mod:`debspring.hand` at rest), N. phase1_mid_deflection_m: distance of the
    card's mid-arclength point from its chord in the first frame (where phase I left it), m.
    """
    s = result.summary()
    c = s["cards"][0]
    p1 = result.phase_one
    nan = math.nan
    load = p1.feed_forward + result.scene.hand.kp * (float(p1.distance[-1]) - p1.target)
    rest = c.get("rest_center")
    out = {"phase1_end_load_N": float(load),
           "phase1_mid_deflection_m": mid_deflection(np.asarray(result.positions[0, 0])),
           "release_time_s": c.get("release_time"), "ejection_speed_m_s": c.get("ejection_speed"),
           "ejection_angle_deg": c.get("ejection_angle"),
           "first_ground_time_s": c.get("first_ground_time"),
           "first_ground_x_m": c.get("first_ground_x"),
           "rest_x_m": rest[0] if rest is not None else None}
    return {k: (nan if v is None else float(v)) for k, v in out.items()}


def mid_deflection(positions: np.ndarray) -> float:
    """Distance (m) of the mid-arclength point of a node chain (N, 2) from its chord."""
    seg = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    half = 0.5 * s[-1]
    mid = np.array([np.interp(half, s, positions[:, 0]), np.interp(half, s, positions[:, 1])])
    chord = positions[-1] - positions[0]
    u = chord / np.linalg.norm(chord)
    rel = mid - positions[0]
    return float(abs(u[0] * rel[1] - u[1] * rel[0]))


@dataclass
class Study:
    """Card 1's observables on the node and step ladders of a scene (see module doc).

    Attributes
    ----------
    key : physical_key of the scene. parameters : the scene's parameters (to_dict).
    base_nodes : N0; base_release_dt, base_flight_dt : dt0 of release and flight, s.
    nodes : node ladder (at dt0); dt_factors : step ladder factors 2^-j (at N0).
    node_values, dt_values : observable -> values along each ladder.
    node_wall, dt_wall : wall-clock seconds of each run.
    """

    key: str
    parameters: dict
    base_nodes: int
    base_release_dt: float
    base_flight_dt: float
    nodes: list[int]
    dt_factors: list[float]
    node_values: dict[str, list[float]]
    dt_values: dict[str, list[float]]
    node_wall: list[float]
    dt_wall: list[float]

    def node_extrapolation(self, name: str) -> Extrapolation:
        """Richardson analysis of observable ``name`` along the node ladder."""
        return extrapolate(self.node_values[name], 2.0)

    def dt_extrapolation(self, name: str) -> Extrapolation:
        """Richardson analysis of observable ``name`` along the step ladder."""
        return extrapolate(self.dt_values[name], 2.0)

    def level_of(self, scene: Scene) -> tuple[int, int] | None:
        """(node index, step index) of a scene's resolution on the ladders, or None."""
        if scene.model.n_nodes not in self.nodes:
            return None
        factor = scene.release.dt / self.base_release_dt
        for j, f in enumerate(self.dt_factors):
            if math.isclose(factor, f, rel_tol=1e-9) and \
                    math.isclose(scene.flight.dt, f * self.base_flight_dt, rel_tol=1e-9):
                return self.nodes.index(scene.model.n_nodes), j
        return None

    def errors_at(self, i: int, j: int) -> dict[str, float]:
        """Estimated discretisation error of every observable at ladder point (i, j)."""
        return {o: self.node_extrapolation(o).errors[i] + self.dt_extrapolation(o).errors[j]
                for o in OBSERVABLES}

    def to_json(self) -> str:
        """The study as JSON (NaN written as NaN)."""
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str) -> "Study":
        """Read a study written by :meth:`to_json`."""
        return cls(**json.loads(text))


def _one_run(scene: Scene) -> tuple[dict[str, float], float]:
    """Card 1's observables of one run of ``scene`` (NaN if it failed) and its wall time."""
    from .spring import SpringError, card_spring
    t0 = time.perf_counter()
    try:
        result = card_spring(scene, out=None, progress=False, render=False)
        values = observables(result) if result.status == "ok" else dict.fromkeys(OBSERVABLES, math.nan)
    except SpringError:
        values = dict.fromkeys(OBSERVABLES, math.nan)
    return values, time.perf_counter() - t0


def at_resolution(scene: Scene, n_nodes: int, dt_factor: float) -> Scene:
    """The scene with ``n_nodes`` nodes and release.dt, flight.dt scaled by ``dt_factor``."""
    return scene.replace(model={"n_nodes": int(n_nodes)},
                         release={"dt": scene.release.dt * dt_factor},
                         flight={"dt": scene.flight.dt * dt_factor})


def run_study(scene: Scene, node_levels: tuple[int, ...] = NODE_LEVELS,
              dt_levels: tuple[int, ...] = DT_LEVELS, progress: bool = False) -> Study:
    """Run card 1 of ``scene`` on the node and step ladders around its resolution.

    Parameters
    ----------
    scene : Scene
        Its n_nodes, release.dt and flight.dt are the base N0, dt0 of the ladders.
    node_levels : levels k of N_k = (N0 - 1) 2^k + 1 (whole counts >= MIN_NODES kept).
    dt_levels : levels j of dt0 / 2^j; must include 0.
    progress : print each run's resolution and wall time.

    Returns
    -------
    Study

    Raises
    ------
    ValueError
        Fewer than 3 levels on a ladder, or a step ladder without its base level 0.
    """
    one = scene.replace(deck={"n_cards": 1}, output={"render": False, "progress": False})
    nodes = node_ladder(one.model.n_nodes, node_levels)
    if len(nodes) < 3 or one.model.n_nodes not in nodes:
        raise ValueError(f"node_levels must give at least 3 node counts including n_nodes = "
                         f"{one.model.n_nodes}, got {nodes} from {node_levels!r}")
    levels = sorted(set(int(j) for j in dt_levels))
    if len(levels) < 3 or levels[0] != 0:
        raise ValueError(f"dt_levels must be at least 3 levels starting at 0, got {dt_levels!r}")
    factors = [2.0**-j for j in levels]
    runs: dict[tuple[int, float], tuple[dict[str, float], float]] = {}
    for n, f in [(n, 1.0) for n in nodes] + [(one.model.n_nodes, f) for f in factors[1:]]:
        runs[(n, f)] = _one_run(at_resolution(one, n, f))
        if progress:
            print(f"[study] N = {n:4d}, dt x {f:g}: {runs[(n, f)][1]:.1f} s", flush=True)
    node_runs = [runs[(n, 1.0)] for n in nodes]
    dt_runs = [runs[(one.model.n_nodes, f)] for f in factors]
    return Study(physical_key(scene), scene.to_dict(), one.model.n_nodes, one.release.dt,
                 one.flight.dt, nodes, factors,
                 {o: [r[0][o] for r in node_runs] for o in OBSERVABLES},
                 {o: [r[0][o] for r in dt_runs] for o in OBSERVABLES},
                 [r[1] for r in node_runs], [r[1] for r in dt_runs])


# ----------------------------------------------------------------------------- the cache

def _study_name(study: Study) -> str:
    return (f"study-{study.key}-n{study.base_nodes}-r{study.base_release_dt:.6g}"
            f"-f{study.base_flight_dt:.6g}.json")


def save_study(study: Study, cache_dir: str | os.PathLike | None = None) -> Path:
    """Write ``study`` into the cache (:mod:`debspring.study_cache`); returns the file."""
    return study_cache.write(cache_dir, _study_name(study), study.to_json())


def cached_studies(scene: Scene, cache_dir: str | os.PathLike | None = None) -> list[Study]:
    """Every cached study of the scene's physical parameters (unreadable files skipped)."""
    out = []
    for text in study_cache.texts(cache_dir, f"study-{physical_key(scene)}-*.json"):
        try:
            out.append(Study.from_json(text))
        except (ValueError, TypeError):
            continue
    return out


def find_study(scene: Scene, cache_dir: str | os.PathLike | None = None,
               run: bool = False, progress: bool = False) -> tuple[Study, tuple[int, int]] | None:
    """A study whose ladders hold the scene's resolution, and its ladder point: cached, or
    (``run``) run around the scene's resolution and cached; None if neither."""
    for study in cached_studies(scene, cache_dir):
        level = study.level_of(scene)
        if level is not None:
            return study, level
    if not run:
        return None
    study = run_study(scene, progress=progress)
    save_study(study, cache_dir)
    return study, study.level_of(scene) or (study.nodes.index(scene.model.n_nodes), 0)


# ----------------------------------------------------------------------------- the API

def error_estimate(scene: Scene, run: bool = False,
                   cache_dir: str | os.PathLike | None = None) -> dict | None:
    """Estimated discretisation error of card 1's observables at the scene's resolution.

    Parameters
    ----------
    scene : Scene
    run : run (and cache) a study when none is cached for this resolution (~1 min for
        the default scene); False: return None instead.
    cache_dir : study cache (default: see :func:`cache_directory`).

    Returns
    -------
    dict or None
        ``{"study": key, "n_nodes", "release_dt_s", "flight_dt_s", "card1": {observable:
        {"error", "from_nodes", "from_steps", "order_nodes", "order_steps"}}, "note"}``,
        errors in the observable's units (s, m, N, m/s, degrees); None when no study.
    """
    found = find_study(scene, cache_dir, run)
    if found is None:
        return None
    study, (i, j) = found
    card1 = {}
    for o in OBSERVABLES:
        en, ed = study.node_extrapolation(o), study.dt_extrapolation(o)
        card1[o] = dict(error=en.errors[i] + ed.errors[j], from_nodes=en.errors[i],
                        from_steps=ed.errors[j], order_nodes=_finite_or_none(en.order),
                        order_steps=_finite_or_none(ed.order))
    return dict(study=study.key, n_nodes=scene.model.n_nodes, release_dt_s=scene.release.dt,
                flight_dt_s=scene.flight.dt, card1=card1,
                note="card 1 run alone (deck.n_cards = 1); error = node-ladder + step-ladder "
                     "Richardson estimate (debspring.resolution); order None: none claimed "
                     "(or the value does not change along that ladder)")


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _ejection_errors(study: Study, i: int, j: int) -> tuple[float, float]:
    """(relative speed error, angle error in rad) at ladder point (i, j)."""
    e = study.errors_at(i, j)
    speed = abs(study.node_extrapolation("ejection_speed_m_s").limit)
    return e["ejection_speed_m_s"] / speed, math.radians(e["ejection_angle_deg"])


def choose_resolution(scene: Scene, tolerance: float, *, cache_dir: str | os.PathLike | None = None,
                      run: bool = True, progress: bool = False) -> tuple[Scene, dict]:
    """The cheapest node count and steps whose estimated error on card 1's ejection is within
    ``tolerance``.

    The ejection speed's error is taken relative to the speed, the angle's in radians (the
    relative error of the velocity across its direction): both must be <= ``tolerance``.
    The candidates are the points of a study's ladders around the scene's resolution
    (cached, or run when ``run``); the coarsest is the one with the fewest node-steps,
    N / (dt / dt0) (ties: fewer nodes). Its wall time is estimated from the study's runs:
    that of its node count times that of its step over the base step's.

    Parameters
    ----------
    scene : Scene
    tolerance : float
        Largest allowed error (-), > 0.
    cache_dir, run, progress : as for :func:`find_study`.

    Returns
    -------
    (Scene, dict)
        The scene at the chosen resolution, and what was chosen and why.

    Raises
    ------
    ValueError
        A tolerance that is not a positive number; one that no resolution of the study
        reaches (the message names the best reachable error and where); no study cached
        and ``run`` False.
    """
    tol = checks.positive("tolerance", tolerance)
    found = find_study(scene, cache_dir, run, progress)
    if found is None:
        raise ValueError(f"no cached resolution study for this scene (key {physical_key(scene)}); "
                         "run one with run=True or debspring spring --estimate-error")
    study, _ = found
    cands = []
    for i, n in enumerate(study.nodes):
        for j, f in enumerate(study.dt_factors):
            es, ea = _ejection_errors(study, i, j)
            cost = study.node_wall[i] * study.dt_wall[j] / study.dt_wall[0]
            cands.append(dict(n_nodes=n, dt_factor=f, speed_rel_error=es, angle_error_rad=ea,
                              worst=max(es, ea), estimated_wall_s=cost))
    ok = [c for c in cands if c["worst"] <= tol]
    if not ok:
        best = min((c for c in cands if math.isfinite(c["worst"])), key=lambda c: c["worst"],
                   default=None)
        where = (f"{best['worst']:.3g} at n_nodes = {best['n_nodes']}, steps x {best['dt_factor']:g}"
                 if best else "none (every level failed)")
        raise ValueError(f"tolerance = {tol:g} is not reached by any resolution within the study's "
                         f"limits (nodes {study.nodes}, steps x {study.dt_factors}); the best "
                         f"reachable estimated error on the ejection is {where}")
    pick = min(ok, key=lambda c: (c["n_nodes"] / c["dt_factor"], c["n_nodes"]))
    chosen = at_resolution(scene.replace(release={"dt": study.base_release_dt},
                                         flight={"dt": study.base_flight_dt}),
                           pick["n_nodes"], pick["dt_factor"])
    why = (f"the coarsest (fewest nodes x steps) of {len(ok)} of {len(cands)} ladder points whose estimated ejection "
           f"error is <= {tol:g}: speed {pick['speed_rel_error']:.2g} (relative), angle "
           f"{pick['angle_error_rad']:.2g} rad, estimated {pick['estimated_wall_s']:.1f} s for card 1")
    return chosen, dict(tolerance=tol, study=study.key, n_nodes=chosen.model.n_nodes,
                        release_dt_s=chosen.release.dt, flight_dt_s=chosen.flight.dt,
                        speed_rel_error=pick["speed_rel_error"],
                        angle_error_rad=pick["angle_error_rad"], why=why, candidates=cands)


def summary_fields(choice: dict | None, estimate: dict | None) -> dict:
    """The keys a run's summary.json gets: ``"resolution"`` (what ``--tolerance`` chose and
    why, without the candidate list) and ``"error_estimate"`` (:func:`error_estimate`)."""
    out: dict = {}
    if choice is not None:
        out["resolution"] = {k: v for k, v in choice.items() if k != "candidates"}
    if estimate is not None:
        out["error_estimate"] = estimate
    return _json_safe(out)


def _json_safe(x: Any) -> Any:
    """Non-finite floats to None, recursively (summary.json is strict JSON)."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x

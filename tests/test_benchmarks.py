"""Smoke tests of the benchmark code paths (issue 6), checked against independent references.

No timing is asserted: the machines are shared and noisy. What is asserted is that the
benchmarks measure the right thing: the reference is right, the chosen resolutions meet
their tolerance, instrumentation and solver switches do not change the physics.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import dense_vs_banded, modal_reference, pyelastica_cantilever, scaling, scenes
from benchmarks.modal_reference import TABULATED_BETA_L, ModalCantilever, mode_shape
from benchmarks.problem import released_cantilever
from debspring import Card, NewtonOptions, frequencies, make_integrator


@pytest.fixture(scope="module")
def card() -> Card:
    return Card.poker()


@pytest.fixture(scope="module")
def ref() -> ModalCantilever:
    return pyelastica_cantilever.reference()


# ------------------------------------------------------------------ the modal reference

def test_roots_match_tabulated_values():
    roots = modal_reference.clamped_free_roots(5)
    assert np.allclose(roots, TABULATED_BETA_L, rtol=0, atol=1e-7)
    # and the asymptote (2n - 1) pi / 2 for a high mode (Blevins 1979, table 8-1)
    assert modal_reference.clamped_free_roots(30)[-1] == pytest.approx(59 * np.pi / 2, abs=1e-12)


def test_mode_shapes_are_clamped_free_and_orthonormal():
    xi = np.linspace(0.0, 1.0, 20001)
    shapes = np.array([mode_shape(b, xi) for b in modal_reference.clamped_free_roots(8)])
    h = xi[1] - xi[0]
    gram = (shapes @ shapes.T - 0.5 * (np.outer(shapes[:, 0], shapes[:, 0])
                                       + np.outer(shapes[:, -1], shapes[:, -1]))) * h
    assert np.allclose(gram, np.eye(8), atol=1e-6)
    assert np.allclose(shapes[:, 0], 0.0, atol=1e-12)                     # w(0) = 0
    assert np.allclose(np.abs(shapes[:, -1]), 2.0, atol=1e-9)             # |phi(L)| = 2
    # w'(0) = 0: near the clamp phi = (beta xi)^2 + O(xi^3), no linear term
    beta = modal_reference.clamped_free_roots(8)
    assert np.allclose(shapes[:, 1], (beta * h) ** 2, rtol=1e-2)
    # free end: w''(L) = 0 (moment) by a one-sided second difference
    d2 = (shapes[:, -1] - 2 * shapes[:, -2] + shapes[:, -3]) / h**2
    assert np.all(np.abs(d2) < 1e-2 * beta**2)


def test_first_frequency_is_the_closed_form(card, ref):
    closed = 1.87510407**2 / (2 * np.pi) * np.sqrt(card.EI / (card.linear_density * card.length**4))
    assert ref.frequencies[0] == pytest.approx(closed, rel=1e-8)
    # debspring's own clamped-free modes converge to it (O(dl^2))
    assert frequencies(card, 201, "clamped-free", 1)[0] == pytest.approx(closed, rel=1e-4)


def test_reference_tip_path_oscillates_at_the_closed_form_frequency(card, ref):
    """The tip path's dominant spectral peak over 4 s (48 periods) sits at f1."""
    t = np.linspace(0.0, 4.0, 2**15, endpoint=False)
    tip = ref.tip(t)
    f_trial = np.linspace(0.97, 1.03, 601) * ref.frequencies[0]
    power = np.abs(np.exp(-2j * np.pi * np.outer(f_trial, t)) @ tip)
    peak = f_trial[np.argmax(power)]
    closed = 1.87510407**2 / (2 * np.pi) * np.sqrt(card.EI / (card.linear_density * card.length**4))
    assert peak == pytest.approx(closed, rel=2e-4)


def test_coefficients_two_ways_and_initial_shape(ref):
    a_analytic = ref.coefficients("analytic")
    a_quad = ref.coefficients("projection")
    assert np.allclose(a_quad, a_analytic, rtol=0, atol=1e-10 * abs(a_analytic[0]))
    x = np.linspace(0.0, ref.length, 9)
    assert np.allclose(ref.displacement(x, 0.0)[0], ref.static_shape(x),
                       atol=1e-5 * ref.tip_deflection)
    assert ref.tip(0.0)[0] == pytest.approx(ref.tip_deflection, rel=1e-5)
    assert ref.tip_velocity(0.0)[0] == pytest.approx(0.0, abs=1e-12)
    # the velocity is the derivative of the path
    t, h = 0.0123, 1e-7
    fd = (ref.tip(t + h) - ref.tip(t - h)) / (2 * h)
    assert ref.tip_velocity(t)[0] == pytest.approx(fd[0], rel=1e-5)


def test_reference_is_converged_in_modes(card, ref):
    fewer = ModalCantilever(ref.length, ref.EI, ref.linear_density, ref.tip_deflection, 30)
    t = np.linspace(0.0, 0.1, 1001)
    assert np.max(np.abs(fewer.tip(t) - ref.tip(t))) < 1e-5 * ref.tip_deflection


# ------------------------------------------------------------------ the error metric

def test_error_metric_is_zero_for_the_reference_itself(ref):
    t = np.arange(0.0, 0.1 + 1e-12, 2e-4)   # coarse, like an implicit code's steps
    err = pyelastica_cantilever.tip_error(t, ref.tip(t), ref.tip_velocity(t), ref)
    assert err < 2e-3
    # and sees a 1% error of the path
    err = pyelastica_cantilever.tip_error(t, 1.01 * ref.tip(t), 1.01 * ref.tip_velocity(t), ref)
    assert err == pytest.approx(0.01, rel=0.01)


# ------------------------------------------------------------------ debspring side

def test_released_cantilever_starts_at_the_reference_deflection(card, ref):
    problem = released_cantilever(41)
    tip = problem.state.positions[-1, 1]
    assert problem.tip_load == pytest.approx(ref.tip_load, rel=1e-12)
    assert tip == pytest.approx(ref.tip_deflection, rel=2e-3)       # O(dl^2) + O(w^2)
    assert np.all(problem.state.velocities == 0.0)


def test_debspring_meets_one_percent_at_the_benchmark_resolution(ref):
    """The setting that wins the 1% comparison (pyelastica_cantilever.DEBSPRING_QUICK)."""
    name, n, dt = pyelastica_cantilever.DEBSPRING_QUICK[1]
    run = pyelastica_cantilever.run_debspring(name, n, dt, ref)
    assert run.error <= 0.01
    assert run.steps == round(pyelastica_cantilever.DURATION / dt)
    # and it is a real result: a tenfold coarser step is far off
    coarse = pyelastica_cantilever.run_debspring(name, n, 10 * dt, ref)
    assert coarse.error > 0.02


def test_fastest_within_picks_the_cheapest_passing_run():
    from benchmarks.timing import Timing
    mk = lambda err, wall: pyelastica_cantilever.Run("x", "s", 1, 1.0, Timing.of([wall]), err,
                                                    np.zeros(1), np.zeros(1))
    runs = [mk(0.005, 3.0), mk(0.009, 1.0), mk(0.02, 0.1), mk(np.inf, 0.01)]
    assert pyelastica_cantilever.fastest_within(runs, 0.01).wall.median == 1.0
    assert pyelastica_cantilever.fastest_within(runs, 0.001) is None


# ------------------------------------------------------------------ PyElastica side

def test_pyelastica_initial_shape_is_inextensible_and_clamped(card, ref):
    n = 20
    dl, pos, d = pyelastica_cantilever.pyelastica_initial_shape(card, n, ref.tip_load)
    lengths = np.linalg.norm(np.diff(pos, axis=1), axis=0)
    assert np.allclose(lengths, dl, rtol=1e-6)
    assert pos[0, 0] == pytest.approx(-0.5 * dl) and np.all(pos[1, :2] == 0.0)
    # tip: w0(L) - w0(dl/2), the clamp section mid-element 0
    assert pos[1, -1] == pytest.approx(ref.tip_deflection - ref.static_shape(0.5 * dl), rel=1e-3)
    for k in range(n):
        frame = d[:, :, k]
        assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-12)
        assert np.allclose(np.cross(frame[0], frame[1]), frame[2], atol=1e-12)  # right-handed
    assert np.allclose(d[1], [[0.0] * n, [0.0] * n, [1.0] * n])  # d2 = +z: in-plane bending


@pytest.mark.skipif(not pyelastica_cantilever.pyelastica_available(),
                    reason="PyElastica not installed (pip install '.[bench]')")
def test_pyelastica_follows_the_reference_over_a_short_window(ref):
    run = pyelastica_cantilever.run_pyelastica(20, 1e-6, ref, duration=5e-3)
    assert run.stable
    assert run.error < 0.01
    assert run.times[0] == 0.0 and np.all(np.diff(run.times) > 0)


# ------------------------------------------------------------------ scaling and dense

def test_instrumented_step_equals_plain_step():
    problem = released_cantilever(21)
    integ = make_integrator("energy-midpoint")
    plain = integ.advance(problem.system, problem.state, 1e-4, problem.constraints)
    with scaling.instrumented() as clock:
        assert clock is not None, "debspring.newton.solve / banded.solve are gone: update scaling.py"
        timed = integ.advance(problem.system, problem.state, 1e-4, problem.constraints)
        assert clock.n_solve == timed.newton_iterations
        assert clock.n_assembly >= clock.n_solve
    assert np.array_equal(plain.state.positions, timed.state.positions)
    from debspring import banded, newton
    assert newton.solve.__name__ == "solve" and banded.solve.__name__ == "solve"  # restored


def test_dense_and_banded_solves_give_the_same_step():
    problem = released_cantilever(31)
    out = {}
    for solver in ("banded", "dense"):
        integ = make_integrator("implicit-euler", NewtonOptions(linear_solver=solver))
        out[solver] = integ.advance(problem.system, problem.state, 1e-4, problem.constraints)
    assert np.allclose(out["dense"].state.positions, out["banded"].state.positions,
                       rtol=0, atol=1e-12)
    assert out["dense"].newton_iterations == out["banded"].newton_iterations


def test_measure_reports_consistent_figures():
    row = scaling.measure(11, "bdf2", repeats=2, min_block=0.01)
    assert row.iterations_per_step >= 1
    assert row.per_step.median == pytest.approx(row.per_iteration.median * row.iterations_per_step,
                                                rel=0.5)
    assert np.isfinite(row.kernel) and row.kernel > 0
    rows = dense_vs_banded.run((11,), rounds=1, repeats=1, min_block=0.01)
    assert rows[0].ratio_step > 0


def test_exponent_fit_and_superlinear_factor():
    n = [201, 1001, 5001]
    assert scaling.fit_exponent(n, [2e-6 * x**1.25 for x in n]) == pytest.approx(1.25)
    rows = [scaling.ScalingRow("x", k, *(2 * [__import__("benchmarks.timing").timing.Timing.of([t])]),
                               1.0, 0.0, 0.0, 1) for k, t in zip(n, [1.0, 5.0, 30.0])]
    assert scaling.superlinear_factor(rows) == pytest.approx(30.0 / (5001 / 201))


# ------------------------------------------------------------------ scenes and CLI

def test_scenes_say_when_the_scene_is_missing(monkeypatch):
    monkeypatch.setattr(scenes, "find_runner", lambda: None)
    row = scenes.measure(4, 1)
    assert row.wall is None and row.note == scenes.NOT_AVAILABLE


def test_cli_rejects_unknown_sections():
    from benchmarks.__main__ import _parse
    assert _parse(["--only", "dense,scaling"]).only == ["dense", "scaling"]
    with pytest.raises(SystemExit):
        _parse(["--only", "nope"])


def test_scene_child_protocol_times_the_runner(monkeypatch):
    calls = []

    def fake_runner(scene, out=None, progress=None, render=None):
        calls.append((scene.deck.n_cards, out, progress, render))
        return type("Result", (), {"steps": 7})()

    monkeypatch.setattr(scenes, "find_runner", lambda: fake_runner)
    out = scenes.measure_in_process(3)
    assert out["wall_s"] >= 0 and out["note"] == "7 steps"
    assert calls == [(3, None, False, False)]   # no output, no progress bar, no rendering


# ------------------------------------------------------------------ one card's step

def test_step_cost_times_the_same_problem_on_both_paths():
    from benchmarks import step_cost
    from debspring import step_kernel
    if not step_kernel.available():
        pytest.skip("numba not installed")
    for scheme, floor in step_cost.CASES:
        *_, numpy_problem, x = step_cost.setup(scheme, floor, fused=False)
        *_, compiled_problem, x2 = step_cost.setup(scheme, floor, fused=True)
        assert numpy_problem.compiled is None and compiled_problem.compiled is not None
        # the same card, state and trial velocity: the same residual and matrix to the last
        # bits (tests/test_step_kernel.py has the tolerance's reasoning)
        r, ab = numpy_problem.linearise(x)
        r2, ab2 = compiled_problem.linearise(x2)
        assert np.abs(r2 - r).max() <= 8 * np.finfo(float).eps * np.abs(r).max()
        assert np.abs(ab2 - ab).max() <= 8 * np.finfo(float).eps * np.abs(ab).max()
    figures = step_cost.measure("implicit-euler", False, blocks=1, calls=2)
    assert set(figures) == set(step_cost.CALLS)
    assert all(t.median > 0 for pair in figures.values() for t in pair)


def test_solve_cost_takes_every_solve_of_a_scene_both_ways(tmp_path):
    """benchmarks.solve_cost on the quick scene: both kinds of solve seen, each timed
    both ways once per call, the two agreeing; and the CSV."""
    from benchmarks import solve_cost
    from debspring import newton_kernel
    if not newton_kernel.available():
        pytest.skip("numba not installed")
    rows = solve_cost.report(tmp_path, "quick")["rows"]
    assert {r[0] for r in rows} == {"newton", "semismooth"}
    for kind, calls, py_total, co_total, py_median, co_median, agree in rows:
        assert calls > 50 and agree
        assert py_total > 0 and co_total > 0
    assert (tmp_path / "solve_cost.csv").read_text().count("\n") == 3


def test_free_flight_benchmark_takes_each_lone_step_both_ways(tmp_path):
    """benchmarks.free_flight on the quick scene: the lane's steps seen, each timed both
    ways, the two agreeing to the bit; the JSON; the lane and the solvers left as they
    were."""
    import json
    from benchmarks import free_flight
    figures = free_flight.report(tmp_path, "quick")
    assert figures["agree"] and figures["steps"] > 100
    assert 0 <= figures["handed_back"] < figures["steps"]
    assert figures["lane_total_s"] > 0 and figures["passes_total_s"] > 0
    assert json.loads((tmp_path / "free_flight.json").read_text())["steps"] == figures["steps"]
    # the timing left the lane on and the solvers as they were
    from debspring.spring import free_flight as lane
    from debspring.spring.semismooth_contact import SemismoothContact
    assert lane.ENABLED and SemismoothContact.step.__name__ == "step"


def test_time_split_accounts_for_the_wall_time_and_leaves_the_physics_alone(tmp_path):
    """benchmarks.time_split on the quick scene: the timed run is the untimed run to the bit
    (its summary, the wall time apart); its kernels, loading and glue are each positive
    and inside the wall time, the cluster kinds' times inside theirs; the files; numba's
    dispatcher and the scene engine put back as they were."""
    import json
    from numba.core.registry import CPUDispatcher
    from benchmarks import time_split
    from debspring import load_scene
    from debspring.spring import card_spring
    from debspring.spring.step import ClusterStep
    take = ClusterStep.take
    f = time_split.report(tmp_path, "quick")
    plain = card_spring(load_scene("quick").replace(output={"render": False, "progress": False}))
    strip = lambda s: {k: v for k, v in s.items() if k != "wall_time_s"}
    assert json.dumps(strip(f["summary"]), sort_keys=True) == \
        json.dumps(strip(plain.summary()), sort_keys=True)
    assert f["status"] == "ok" and f["kernel_calls"] > 1000
    assert 0.0 < f["kernels_s"] < f["wall_s"] and 0.0 < f["glue_s"] < f["wall_s"]
    assert f["loading_s"] >= 0.0
    assert 0.0 < f["phase_one_s"] + f["cluster_steps_s"] <= f["wall_s"]
    for r in f["kinds"].values():
        assert r["steps"] > 0 and 0.0 <= r["kernels_s"] + r["loading_s"] <= r["wall_s"]
    assert "flight" in f["kinds"]         # the quick scene's card flies alone
    assert json.loads((tmp_path / "time_split.json").read_text())["kinds"].keys() == f["kinds"].keys()
    assert (tmp_path / "time_split.png").stat().st_size > 0
    assert len((tmp_path / "time_split.csv").read_text().splitlines()) == len(f["kinds"]) + 1
    assert "__call__" not in CPUDispatcher.__dict__ and ClusterStep.take is take
    # the pieces of a cluster step: those a lone card on the floor meets, timed inside
    # the cluster steps, and put back
    for label in ("contact sets: constraints", "contact sets: rules (update)", "books: account",
                  "checks: accept"):
        r = f["pieces"][label]
        assert r["calls"] > 0 and 0.0 <= r["kernels_s"] <= r["wall_s"] <= f["cluster_steps_s"]
    from debspring.contact import ContactSet
    from debspring.spring import budget
    assert ContactSet.constraints.__name__ == "constraints"
    assert isinstance(budget.Books.__dict__["obstacle_work"], staticmethod)
    assert budget.Books.__dict__["obstacle_work"].__func__.__name__ == "obstacle_work"


def test_contact_solvers_benchmark_runs_both_solvers_on_the_same_scene(tmp_path):
    """benchmarks.contact_solvers on the default scene cut short (0.05 s after the first
    release): a row per solver, both release card 1 at the same ejection within the
    issue's 1 % (measured 6e-4 and 1e-3 relative on the whole scene), and the CSV has
    them."""
    from benchmarks import contact_solvers as cs
    rows = [cs.measure("default", c, {"max_time": 0.05}) for c in cs.SOLVERS]
    assert [r["contact"] for r in rows] == list(cs.SOLVERS)
    a, b = rows
    assert a["ejection_speed_m_s"] == pytest.approx(b["ejection_speed_m_s"], rel=1e-2)
    assert a["ejection_angle_deg"] == pytest.approx(b["ejection_angle_deg"], rel=1e-2)
    assert all(r["unresolved"] == 0 and r["max_card_penetration_m"] <= 1e-5 for r in rows)


def test_deck_spread_runs_the_decks_it_names_and_flags_broken_physics(tmp_path):
    """benchmarks.deck_spread on two 2-card decks, one a process: each deck's physics
    figures are those of deck_cost.run on the same deck in this process (the spread runs
    the decks it says, whatever the worker), a CSV row a deck; a deck whose figures break
    the issue's physics is named with what it breaks."""
    from benchmarks import deck_cost, deck_spread
    data = deck_spread.run(2, (0.05, 0.06), workers=2)
    assert [d["release_interval_s"] for d in data["decks"]] == [0.05, 0.06]
    direct = deck_cost.run(2, release_interval=0.06)["figures"]
    spread = data["decks"][1]
    for key in ("world_steps", "simulated_s", "max_card_penetration_m", "energy_closure",
                "min_dissipation_entry_J", "landed", "at_rest"):
        assert spread[key] == direct[key], key
    assert data["summary"]["physics_ok"] and data["summary"]["decks"] == 2
    assert data["summary"]["target_s"] is None      # the issue's 120 s is the 52-card deck's
    assert sum(spread["wall_by_kind_s"].values()) <= spread["wall_time_s"]
    deck_spread.write(tmp_path, data)
    rows = (tmp_path / "deck_spread.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].endswith(",ok")
    broken = dict(direct, max_card_penetration_m=2e-5, at_rest=1, min_dissipation_entry_J=-1e-9,
                  forced_steps=1)
    failures = deck_spread.physics_failures(broken)
    assert len(failures) == 4 and any("penetration" in f for f in failures)
    assert "1 forced step" in failures


def test_deck_spread_keeps_the_decks_that_ran_when_one_breaks(monkeypatch):
    """A deck whose run raises is recorded with its error and fails the physics; the
    decks that ran keep their figures and give the median."""
    from benchmarks import deck_spread
    real = deck_spread._one

    def one(job):
        if job[1] == 0.06:
            raise RuntimeError("a step did not converge")
        return real(job)

    monkeypatch.setattr(deck_spread, "_one", one)
    data = deck_spread.run(2, (0.05, 0.06), workers=1, progress=False)
    ok, broken = data["decks"]
    assert broken["physics_failures"] == ["error: RuntimeError: a step did not converge"]
    assert ok["physics_failures"] == [] and not data["summary"]["physics_ok"]
    assert data["summary"]["median_wall_s"] == ok["wall_time_s"]
    assert "error" in deck_spread.table(data)


def test_awake_split_parts_a_rigid_motion_and_a_vibration():
    """The rigid part of a card's kinetic energy is all of it for a rigid motion (a
    translation and a spin about the centre of mass) and none of it for a mode shape
    with no momentum and no angular momentum (closed forms)."""
    from benchmarks.awake_split import classify, kinetic_split
    n = 25
    x = np.linspace(0.0, 0.0889, n)
    q = np.c_[x, np.zeros(n)]
    masses = np.full(n, 7.5e-5)
    masses[[0, -1]] *= 0.5
    center = masses @ q / masses.sum()
    omega, vc = 30.0, np.array([0.2, -0.1])
    r = q - center
    v = vc + omega * np.c_[-r[:, 1], r[:, 0]]
    total, rigid, vib = kinetic_split(masses, q, v)
    inertia = float(masses @ (r * r).sum(axis=1))
    expected = 0.5 * masses.sum() * float(vc @ vc) + 0.5 * inertia * omega**2
    assert total == pytest.approx(expected, rel=1e-12)
    assert rigid == pytest.approx(total, rel=1e-12)
    assert abs(vib) < 1e-12 * total
    # a symmetric bending shape (even about the middle) minus its mean: no momentum, no spin
    shape = np.cos(2.0 * np.pi * (x - center[0]) / 0.0889)
    shape -= (masses @ shape) / masses.sum()
    v = np.c_[np.zeros(n), 0.01 * shape]
    total, rigid, vib = kinetic_split(masses, q, v)
    assert rigid < 1e-12 * total
    assert vib == pytest.approx(total, rel=1e-12)
    threshold = 0.5 * masses.sum() * 5e-3**2
    assert vib == pytest.approx(0.5 * 0.5 * masses.sum() * 0.01**2, rel=0.05)   # mean cos^2 1/2
    assert classify(rigid, vib, threshold) == "vibration only"     # 4.5e-8 J against 2.25e-8 J
    assert classify(rigid, 0.5 * threshold, threshold) == "quiet"
    assert classify(2 * threshold, 0.0, threshold) == "rigid motion"


def test_scene_rows_are_judged_against_every_issue_that_set_a_target(tmp_path):
    """The default scene is judged against issue 6's 10 s and issue 13's 3 s, the deck
    against issue 13's 120 s: a scene between them passes one and fails the other."""
    from benchmarks.report import Report
    from benchmarks.scenes import SceneRow
    from benchmarks.timing import Timing
    rep = Report(tmp_path, {}, quick=True)
    rep.scenes([SceneRow("default (4 cards)", 4, Timing.of([6.5])),
                SceneRow("fast default", 4, Timing.of([3.0])),
                SceneRow("deck (52 cards)", 52, Timing.of([120.5]))])
    assert rep.verdicts == [
        "item 5 default (4 cards): 6.5 s issue 6 < 10 s: PASS, issue 13 <= 3 s: FAIL",
        "item 5 fast default: 3.0 s issue 6 < 10 s: PASS, issue 13 <= 3 s: PASS",
        "item 5 deck (52 cards): 120.5 s issue 13 <= 120 s: FAIL"]

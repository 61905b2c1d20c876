"""The twisted card spring (issue 15, item 4): one card as a 3-D plate, bent and twisted
in the hand, sprung against the thumb, landing on the floor with Coulomb friction.

The runs use a coarse 7 x 5 mesh and stop 5 ms after the release where the test is about
ejection (the card has left the thumb 4.4-4.8 ms after it; phase I, about 0.3-0.4 s
simulated, is most of their cost); the gains are twist.toml's (kp 50 N/m, kd 1 N s/m),
which end phase I sooner and nearer the target than the beam scene's defaults. Each run
takes 3-9 s on one core, so they are marked slow.
"""

from __future__ import annotations

import numpy as np
import pytest

from debspring import Scene, card_spring
from debspring.plate.mesh import MIN_NODES
from debspring.plate.phase_one import twist_angle
from debspring.scene import PLATE_MIN_NODES

ONE = {"n_cards": 1, "last_stack": "none"}
QUIET = {"render": False, "progress": False}


def plate_scene(twist: float, kp: float = 50.0, kd: float = 1.0, **sections) -> Scene:
    model = {"kind": "plate", "nx": 7, "ny": 5, **sections.pop("model", {})}
    return Scene().replace(model=model, hand={"twist": twist, "kp": kp, "kd": kd},
                           deck=ONE, output=QUIET, **sections)


# -- bad input ----------------------------------------------------------------------------

def test_twist_on_a_beam_names_both_keys():
    with pytest.raises(ValueError, match=r"hand\.twist = 10 deg.*model\.kind.*'beam'"):
        Scene().replace(hand={"twist": 10.0})


@pytest.mark.parametrize("key", ["nx", "ny"])
def test_mesh_below_minimum_names_the_key(key):
    assert PLATE_MIN_NODES == MIN_NODES
    with pytest.raises(ValueError, match=rf"model\.{key} must be an integer >= 3, got 2"):
        Scene().replace(model={"kind": "plate", key: 2})


def test_plate_scene_refuses_a_deck_and_a_frozen_stack():
    with pytest.raises(ValueError, match=r"deck\.n_cards = 4.*allowed: 1"):
        card_spring(Scene().replace(model={"kind": "plate"}, output=QUIET))
    for behind in ("card", "frozen"):      # the default, the rest of the deck's front card
        with pytest.raises(ValueError, match=rf"deck\.last_stack = '{behind}'.*allowed: 'none'"):
            card_spring(Scene().replace(model={"kind": "plate"},
                                        deck={"n_cards": 1, "last_stack": behind}, output=QUIET))


def test_twist_angle_of_a_helicoid():
    """A flat card whose rows across the width turn linearly along the length by 7 deg:
    the measure gives 7 deg (to round-off), and 0 for the flat card."""
    nx, ny, L, W = 9, 5, 0.0889, 0.0635
    s, w = np.meshgrid(np.linspace(0, L, nx), np.linspace(-W / 2, W / 2, ny))
    phi = np.radians(7.0) * (1.0 - s / L)           # the bottom edge turned by +7 deg
    q = np.column_stack([(w * np.sin(phi)).ravel(), s.ravel(), (w * np.cos(phi)).ravel()])
    assert abs(twist_angle(q, nx, ny) - 7.0) < 1e-12
    q[:, 0] = 0.0
    q[:, 2] = w.ravel()
    assert abs(twist_angle(q, nx, ny)) < 1e-12


# -- runs ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ejections(tmp_path_factory):
    """Twist at ejection by hand.twist (runs stopped 5 ms after release, still in phase II:
    the card has left the thumb but not yet its leave_time of 1 ms later); the untwisted
    run writes its outputs (test_outputs)."""
    out = tmp_path_factory.mktemp("plate_untwisted")
    runs = {tw: card_spring(plate_scene(tw, flight={"max_time": 0.005}),
                            out=out if tw == 0.0 else None)
            for tw in (0.0, 5.0, 10.0)}
    return runs, out


@pytest.mark.slow
def test_twist_at_ejection_grows_with_the_hand_twist(ejections):
    """Phase I ends twisted by hand.twist (measured 9.99893 deg at 10: the top edge and
    the thumb's edge are held, the card between them in equilibrium). Untwisted, the card
    leaves with 0.13 deg of twist (the mesh's diagonals all run one way, so it is not
    mirror-symmetric); twisted, its twisting mode (66 Hz, half a period about the 4 ms it
    takes to leave the thumb) has turned the twist over: -5.18 deg at 5, -10.75 at 10.
    The response is linear in the twist as a small-twist response must be: the ratio of
    the changes from twist 0 is 2.05 (2 for linear)."""
    runs, _ = ejections
    assert all(r.cards[0].leave_time is not None for r in runs.values())
    tw = {k: r.extras["plate"]["twist_at_ejection_deg"] for k, r in runs.items()}
    end = runs[10.0].extras["plate"]["twist_end_of_phase_one_deg"]
    assert abs(end - 10.0) < 1e-2
    assert abs(tw[0.0]) < 0.3
    assert abs(tw[0.0]) < abs(tw[5.0]) < abs(tw[10.0])
    assert abs((tw[10.0] - tw[0.0]) / (tw[5.0] - tw[0.0]) - 2.0) < 0.1
    for r in runs.values():
        # measured 8.5e-14 to 2.6e-13, round-off over ~350 steps (the issue asks for 1e-6):
        # held at 3e-12, about 10x
        assert r.energy_closure < 3e-12


@pytest.mark.slow
def test_lands_and_rests_without_penetration():
    """The twisted card to rest on a floor 5 cm below the thumb (implicit Euler and a
    flight step of 4 ms, four times the scene's, to keep the run short: 164 steps after
    the release instead of 652; implicit Euler's loss is booked as numerical): it lands
    (0.37 s after the release), rests on the floor, the books close and no node goes into
    the floor."""
    r = card_spring(plate_scene(10.0, model={"integrator": "implicit-euler"},
                                flight={"ground_height": -0.05, "dt": 4e-3}))
    c = r.cards[0]
    assert r.status == "ok"
    assert c.first_ground_time is not None and c.rest_time is not None
    assert c.landed_on == "floor"
    # the card lies flat on the floor: its centre half a thickness (1.5e-4 m) above it,
    # measured 1.5e-4 m; 1e-3 m fails for a card resting on an edge or bowed up
    assert abs(c.rest_center[1] + 0.05) < 1e-3
    # the active set keeps every node on the floor: measured 2.6e-18 m (the engine's
    # tolerance is 1e-6 m)
    assert r.max_ground_penetration <= 1e-6
    assert r.energy_closure < 1e-12              # measured 2.1e-14, round-off


@pytest.mark.slow
def test_untwisted_plate_ejects_as_the_beam():
    """Ejection speed of the untwisted plate scene (13 x 9 nodes, the scene default)
    against the beam scene's, one card, the same bend (end_to_end_ratio 0.85) and gains
    (twist.toml's, kp 50 N/m and kd 1 N s/m, for all three: phase I ends within 1e-4 of
    the target). Measured: 2.2383 m/s against the beam's 2.1414 (stiffness_model "beam",
    EI) and 2.2449 ("plate-strip", EI / (1 - nu^2)): ratios 1.0452 and 0.9971. The plate
    carries D b = EI / (1 - nu^2) in cylindrical bending (b^2 / (R h) ~ 300: the card is
    wide), so its stored energy at the same bend is 1 / (1 - nu^2) = 1.099 times the EI
    beam's and its speed sqrt(1.099) = 1.048 times; it agrees with the plate strip to
    0.3 %, the rest being the free sides' anticlastic boundary layer (width ~ sqrt(R h), a
    few mm, where the stiffness falls toward EI) and the meshes. (At 7 x 5 nodes the ratio
    to the beam is 1.011, at 11 x 7 1.040.) Tolerances: 0.5 % about the measured ratios, a
    sixth of the 7 x 5 mesh's shift; the angles agree to 0.016 deg, held at 0.1 deg."""
    plate = card_spring(plate_scene(0.0, model={"nx": 13, "ny": 9},
                                    flight={"max_time": 0.005}))
    beams = {sm: card_spring(Scene().replace(card={"stiffness_model": sm},
                                             hand={"kp": 50.0, "kd": 1.0}, deck=ONE,
                                             flight={"max_time": 0.005}, output=QUIET))
             for sm in ("beam", "plate-strip")}
    v = plate.cards[0].ejection_speed
    assert abs(v / beams["beam"].cards[0].ejection_speed - 1.0452) < 5e-3
    assert abs(v / beams["plate-strip"].cards[0].ejection_speed - 0.9971) < 5e-3
    assert abs(plate.cards[0].ejection_angle - beams["beam"].cards[0].ejection_angle) < 0.1


@pytest.mark.slow
def test_outputs(ejections):
    """summary.json with the plate's section, energy.csv and the VTK series of the surface
    (the untwisted run of ``ejections``, stopped by flight.max_time in phase II, still
    writes them)."""
    import json

    import meshio
    runs, out = ejections
    r = runs[0.0]
    s = json.loads((out / "summary.json").read_text())
    assert s["plate"]["nx"] == 7 and "twist_at_ejection_deg" in s["plate"]
    assert s["cards"][0]["energy"]["hand_work"] > 0.0
    assert abs(s["energy_closure"]) < 3e-12      # as the run's own, round-off
    assert (out / "energy.csv").stat().st_size > 0
    frames = sorted((out / "frames").glob("*.vtu"))
    assert (out / "cards.pvd").is_file() and len(frames) == len(r.times)
    mesh = meshio.read(frames[-1])
    assert mesh.points.shape == (35, 3) and len(mesh.cells_dict["triangle"]) == 48
    assert np.allclose(mesh.points, r.positions[-1, 0])

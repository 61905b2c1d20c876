"""Scene files: defaults in one place, errors naming the key, the file and the line."""


import pytest

from debspring.scene import Scene, SceneError, builtin_scenes, load_scene, parse_scene


def test_builtin_default_scene_equals_the_documented_defaults():
    scene = load_scene("default")
    assert scene.to_dict() == Scene(name="default").to_dict()
    assert {"default", "paper"} <= set(builtin_scenes())


def test_paper_scene_is_the_round_rod():
    p = load_scene("paper")
    card = p.card.card()
    r = 9.537e-4
    # equivalent rectangle: same area and second moment as the rod
    assert card.area == pytest.approx(3.141592653589793 * r**2, rel=1e-12)
    assert card.second_moment == pytest.approx(3.141592653589793 * r**4 / 4, rel=1e-12)
    assert (p.model.n_nodes, p.hand.kp, p.hand.kd, p.hand.feed_forward) == (50, 0.05, 0.01, 0.036)
    assert p.deck.stack == "frozen" and p.deck.spacing == 3e-4


def test_paper_scene_runs_to_rest_with_the_codes_gains():
    """The paper code's PD gains hold the rod in equilibrium 6.1 % short of its target
    (measured), past the default 1 % tolerance that would stop phase I; the scene's 7 %
    lets it run, as the code did (it ended phase I at a fixed time): released, landed and
    at rest, its books closed."""
    from debspring import card_spring
    scene = load_scene("paper").replace(output={"render": False, "progress": False})
    r = card_spring(scene)
    assert r.status == "ok", r.message
    error = r.phase_one.error
    assert 0.01 < error < scene.hand.target_tolerance
    assert error == pytest.approx(0.0614, abs=0.002)
    c = r.cards[0]
    assert c.release_time is not None and c.first_ground_time is not None and c.rest_time is not None
    assert r.summary()["energy_closure"] <= 1e-6


def test_unknown_key_names_key_file_and_line(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[card]\nlength = 0.09\n\n[hand]\nkp = 1.0\nkpp = 2.0\n")
    with pytest.raises(SceneError) as e:
        load_scene(f)
    msg = str(e.value)
    assert "hand.kpp" in msg and str(f) in msg and "line 6" in msg


def test_unknown_section_is_an_error(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[cards]\nlength = 0.09\n")
    with pytest.raises(SceneError, match=r"cards.*line 1"):
        load_scene(f)


def test_malformed_toml_names_file_and_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[card]\nlength = = 3\n")
    with pytest.raises(SceneError) as e:
        load_scene(f)
    assert str(f) in str(e.value) and "line 2" in str(e.value)


def test_bad_value_names_key_and_line(tmp_path):
    f = tmp_path / "neg.toml"
    f.write_text("[deck]\nn_cards = 2\n[card]\nwidth = 0.06\nthickness = -0.3e-3\n")
    with pytest.raises(SceneError) as e:
        load_scene(f)
    assert "card.thickness" in str(e.value) and "line 5" in str(e.value)
    with pytest.raises(SceneError, match="must be a number"):
        parse_scene('[flight]\ndt = "fast"\n', "x.toml")


def test_replace_rejects_unknown_keys_and_validates():
    s = Scene().replace(deck={"n_cards": 52})
    assert s.deck.n_cards == 52 and s.deck.face(51) not in s.deck.faces[:4]
    assert len({s.deck.face(i) for i in range(52)}) == 52
    with pytest.raises(SceneError):
        Scene().replace(deck={"cards": 3})
    with pytest.raises(ValueError, match="hand.end_to_end_ratio"):
        Scene().replace(hand={"end_to_end_ratio": 1.2})
    with pytest.raises(ValueError, match="model.bending_damping"):
        Scene().replace(model={"bending_damping": -1e-5})


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        load_scene(tmp_path / "nope.toml")

"""validation.backing: card 1's ejection against what stands behind it."""

import csv

import pytest

from debspring import coupling, detect_kernel, load_scene
from debspring.spring.sleeping import Sleeping
from debspring.spring.world import World
from validation import backing

QUICK = load_scene("quick")      # 15 nodes


@pytest.fixture(scope="module")
def rows():
    return {name: backing.run_one(QUICK, name, 15, 1e-4)
            for name in ("reserve", "still", "frozen", "one-way", "polyline")}


def test_the_backings_give_does_not_matter_its_contact_model_does(rows):
    reserve, still, frozen = rows["reserve"], rows["still"], rows["frozen"]
    assert all(r["status"] == "ok" for r in rows.values())
    # a held card pushed back and the same card kept still: measured 0.014 deg and 1.7e-4
    # of the speed apart (0.005 deg at 25 nodes, 0.001 deg at 29)
    assert abs(reserve["ejection_angle_deg"] - still["ejection_angle_deg"]) <= 0.1
    assert reserve["ejection_speed_m_s"] == pytest.approx(still["ejection_speed_m_s"], rel=2e-3)
    # the rigid fitted curve through the obstacle contact: 18.3 deg lower here (17.9 at 25
    # nodes, 17.7 at 97: docs/deck/README.md, tenth session), not a discretisation error
    drop = reserve["ejection_angle_deg"] - frozen["ejection_angle_deg"]
    assert 15.0 < drop < 21.0


def test_one_way_card_contact_is_the_obstacle_contact(rows):
    # card-card contact without the backing's nodes on the front card gives what the
    # obstacle contact gives on the same shape (measured 16.35 and 16.08 deg; 19.71 and
    # 19.56 at 25 nodes), not what the two-way contact gives (26.86 deg): the backing's end
    # nodes pressing on the front card's face are what decides
    one_way, line = rows["one-way"]["ejection_angle_deg"], rows["polyline"]["ejection_angle_deg"]
    assert abs(one_way - line) <= 1.0
    assert rows["still"]["ejection_angle_deg"] - one_way > 8.0


def test_stand_ins_are_put_back_and_names_checked(tmp_path):
    def now():
        return (Sleeping.asleep_near, Sleeping.wake_held, World.frozen_stack, coupling.detect,
                detect_kernel.candidates)
    before = now()
    for name in ("still", "one-way", "polyline"):
        with backing.backing(name):
            assert now() != before
        assert now() == before
    with pytest.raises(ValueError, match=r"backing = 'palm': allowed: 'reserve', 'still'"):
        backing.run_one(QUICK, "palm", 15, 1e-4)
    with pytest.raises(ValueError, match=r"level = 'huge': allowed: 'quick', 'full'"):
        backing.study(QUICK, "huge")


def test_write_keeps_every_row(rows, tmp_path):
    paths = backing.write(list(rows.values()), tmp_path)
    assert [p.name for p in paths] == ["backing.csv", "backing.json", "backing.png"]
    with paths[0].open() as f:
        got = list(csv.DictReader(f))
    assert [r["backing"] for r in got] == ["reserve", "still", "frozen", "one-way", "polyline"]
    assert float(got[2]["ejection_angle_deg"]) == rows["frozen"]["ejection_angle_deg"]
    assert paths[2].stat().st_size > 10_000


def test_the_command_writes_its_files(tmp_path, monkeypatch, capsys):
    from validation.__main__ import main
    whole = backing.study
    # the thumb alone, the quick ladder (three runs of the quick scene): the command's wiring
    monkeypatch.setattr(backing, "study", lambda scene, level: whole(scene, level, ("none",), False))
    assert main(["backing", "quick", "--out", str(tmp_path / "b"), "--level", "quick"]) == 0
    printed = capsys.readouterr().out
    assert printed.count("\nnone ") == 3 and "wrote" in printed
    assert {p.name for p in (tmp_path / "b").iterdir()} >= {"backing.csv", "backing.json", "backing.png"}

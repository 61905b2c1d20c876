"""Fixtures shared by test files."""

from __future__ import annotations

import pytest

#: Fixtures that hold the quick report's runs (1.5-2 minutes).
_REPORT_FIXTURES = {"_quick_report_run", "quick_report", "default_scene_study"}


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist's ``--dist loadgroup`` (README's test command): the tests that ask
    for the quick report run on one worker, so that it is built once, not once a worker;
    every other test file runs on one worker, so that its module fixtures (a plate scene,
    a suit of 13 cards) are made once. The report's tests come first: the longest group
    starts while the other worker takes the rest."""
    for item in items:
        if _REPORT_FIXTURES & set(getattr(item, "fixturenames", ())):
            group = "quick_report"
        else:
            group = item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: item.get_closest_marker("xdist_group").args[0] != "quick_report")


@pytest.fixture(scope="session")
def _quick_report_run(tmp_path_factory):
    """The quick validation report, built once a session (about 1.5 minutes on 2 cores),
    with the card-1 resolution studies (debspring.resolution.run_study) its scene
    convergence section ran: (out, sections, [(scene, study), ...])."""
    from debspring import resolution
    from validation.report import build_report
    studies = []
    run_study = resolution.run_study

    def recording(scene, *args, **kwargs):
        study = run_study(scene, *args, **kwargs)
        studies.append((scene, study))
        return study

    out = tmp_path_factory.mktemp("report")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(resolution, "run_study", recording)
        sections = build_report(out, "quick")
    return out, sections, studies


@pytest.fixture(scope="session")
def quick_report(_quick_report_run):
    """The quick validation report (out, sections): its tolerances (test_tolerances) and
    its serial studies (test_validation_executor)."""
    out, sections, _ = _quick_report_run
    return out, sections


@pytest.fixture(scope="session")
def default_scene_study(request):
    """(scene, study): card 1 of the default scene on the quick report's ladders (nodes 13,
    25, 49; steps x 1, 1/2, 1/4), the study of the report's scene convergence section.

    Where the session runs the quick report, this is the report's own study (the same
    runs, made once); otherwise (test_resolution alone) the same study is run here, about
    15 s on one core."""
    from debspring import load_scene, resolution
    from validation.scene_convergence import SETTINGS
    if any("quick_report" in item.fixturenames for item in request.session.items):
        _, _, studies = request.getfixturevalue("_quick_report_run")
        found = [(sc, st) for sc, st in studies if sc.name == "default"]
        assert len(found) == 1, f"the quick report ran {len(found)} studies of the default scene"
        return found[0]
    scene = load_scene("default")
    cfg = SETTINGS["quick"]
    return scene, resolution.run_study(scene, cfg["node_levels"], cfg["dt_levels"])

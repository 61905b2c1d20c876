"""The validation report's viewer pages: a slider over the steps of a ParaView collection."""

from __future__ import annotations

import meshio
import numpy as np

from debspring.viewer.series import MODE_SCALE, build_series_viewer
from test_viewer import console_errors, decode, open_page, payload_of
from validation.vtk_output import PvdEntry, write_polyline, write_pvd


def collection(tmp_path):
    """Two steps: a debspring curve each, and a reference file holding both modes."""
    x = np.linspace(0.0, 0.1, 11)
    shapes = np.stack([np.sin(np.pi * x / 0.1), np.sin(2 * np.pi * x / 0.1)])
    entries = []
    ref = tmp_path / "ref.vtu"
    idx = np.arange(len(x) - 1)
    meshio.write(ref, meshio.Mesh(np.column_stack([x, 0 * x, 0 * x]),
                                  [("line", np.column_stack([idx, idx + 1]))],
                                  point_data={"mode_1": shapes[0], "mode_2": shapes[1]}))
    for k in (1, 2):
        deb = write_polyline(tmp_path / f"deb_{k}.vtu", np.column_stack([x, 0.004 * shapes[k - 1]]))
        entries += [PvdEntry(deb, k, 0, f"debspring mode {k}"), PvdEntry(ref, k, 1, "reference modes")]
    return write_pvd(tmp_path / "modes.pvd", entries), x, shapes


def test_series_page_steps_over_the_modes(tmp_path):
    pvd, x, shapes = collection(tmp_path)
    page = build_series_viewer(pvd)
    data = payload_of(page.read_text(encoding="utf-8"))
    assert len(data["steps"]) == 2 and len(data["items"]) == 4
    for it in data["items"]:
        k = it["step"] + 1
        pts = decode(it["points"], "<f8").reshape(-1, 3)
        assert np.array_equal(pts[:, 0], x) and np.all(pts[:, 1] == 0)   # drawn in (x, 0, y)
        want = 0.004 * shapes[k - 1] if it["part"] == 0 else MODE_SCALE * 0.1 * shapes[k - 1]
        assert np.max(np.abs(pts[:, 2] - want)) <= 1e-15


def test_series_page_opens_in_the_browser(tmp_path):
    pvd, _, _ = collection(tmp_path)
    page = build_series_viewer(pvd)
    console, dom = open_page(page.as_uri() + "#step=1", tmp_path, screenshot=False)
    assert console_errors(console) == [], console
    assert "debspring-viewer ready frame=1" in console
    assert "step 2 (time step 2): debspring mode 2" in dom


def test_report_index_links_a_viewer_for_each_vtk_collection(tmp_path):
    from validation import report
    report.build_report(tmp_path, "quick", only=["shapes"])     # about 2 s
    index = (tmp_path / "index.html").read_text(encoding="utf-8")
    page = tmp_path / "vtk" / "shapes.html"
    assert page.is_file() and 'href="vtk/shapes.html"' in index
    data = payload_of(page.read_text(encoding="utf-8"))
    # one step a buckled case, with debspring, the FEM and the closed-form elastica
    assert len(data["items"]) == 3 * len(data["steps"]) and {i["part"] for i in data["items"]} == {0, 1, 2}

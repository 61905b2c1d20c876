"""The plate model: debspring.plate beside the Kirchhoff FEM, the beam and closed forms.

* Free, clamped-free and pinned card: the lowest modes of :func:`debspring.plate.frequencies`
  against the converged BFS plate of :mod:`reference_fem.plate`, with their labels, and the
  planar beam's bending modes beside them (the beam has no twisting mode);
* simply supported card against Navier (Leissa 1969, sec. 4.1);
* linear buckling against reference_fem's 0.940 pi^2 D b / L^2, and at nu = 0 the squeeze to
  end_ratio 0.5 against the closed-form elastica (Timoshenko & Gere 1961, 2.7);
* convergence of the free modes by mesh size, with the fitted order, and the modes as VTK.
"""

from __future__ import annotations

import meshio
import numpy as np

from debspring import Card
from debspring import frequencies as beam_frequencies
from debspring.plate import buckle, buckling_load, frequencies
from reference_fem import analytic
from reference_fem import plate as ref_plate

from . import plotting
from .results import Section
from .tolerances import Tolerances

SETTINGS = {
    "quick": dict(mesh=(41, 29), ss_mesh=(61, 43), meshes=((11, 8), (21, 15), (41, 29)),
                  cells=16, squeeze_nodes=81),
    "full": dict(mesh=(41, 29), ss_mesh=(61, 43),
                 meshes=((11, 8), (16, 11), (21, 15), (31, 22), (41, 29), (61, 43)),
                 cells=24, squeeze_nodes=81),
}


def _modes_table(section: Section, tolerances: Tolerances, card: Card, s: dict) -> None:
    rows = []
    for support, count in (("free", 6), ("clamped-free", 3), ("pinned", 3)):
        ref = ref_plate.plate_frequencies(card, s["cells"], support, count)
        ours = frequencies(card, *s["mesh"], support, count)
        beam = beam_frequencies(card, 51, support, 3)
        err = ours.frequencies / ref.frequencies - 1.0
        for k in range(count):
            rows.append([support, k + 1, ref.labels[k], ours.labels[k], ref.frequencies[k],
                         ours.frequencies[k], err[k]])
        section.checks.append(tolerances.check("plate.max_mode_rel_error",
                                               f"{support}, {count} modes, "
                                               f"{s['mesh'][0]}x{s['mesh'][1]}",
                                               float(np.abs(err).max())))
        section.checks.append(tolerances.check(
            "plate.max_label_mismatches", support,
            float(sum(a != b for a, b in zip(ref.labels, ours.labels)))))
        rows.append([support, "beam (51 nodes, EI)", "bending-length", "", "", beam[0], ""])
    section.add_table("plate_model_modes", "Plate modes: reference_fem BFS against debspring.plate "
                      f"({s['mesh'][0]}x{s['mesh'][1]} nodes), Hz, and the planar beam's first "
                      "bending mode", ["support", "mode", "reference label", "debspring label",
                                       "reference Hz", "debspring Hz", "rel. error"], rows)


def _navier(section: Section, tolerances: Tolerances, card: Card, s: dict) -> None:
    navier = analytic.plate_navier_frequencies(card, 4)
    ours = frequencies(card, *s["ss_mesh"], "simply-supported", 4)
    err = ours.frequencies / navier.frequencies - 1.0
    section.add_table("plate_model_navier", "Simply supported card against Navier, Hz",
                      ["(m, n)", "Navier Hz", "debspring Hz", "rel. error"],
                      [[f"({m}, {n})", a, b, e] for (m, n), a, b, e in
                       zip(navier.orders, navier.frequencies, ours.frequencies, err)])
    section.checks.append(tolerances.check("plate.max_navier_rel_error",
                                           f"{s['ss_mesh'][0]}x{s['ss_mesh'][1]}",
                                           float(np.abs(err).max())))


def _buckling(section: Section, tolerances: Tolerances, card: Card, s: dict) -> None:
    ref = ref_plate.plate_buckling_load(card, s["cells"])
    ours = buckling_load(card, *s["mesh"])
    flat = Card.poker(poisson_ratio=0.0)
    exact = analytic.elastica_solution(0.5)
    eq = buckle(flat, s["squeeze_nodes"], 5, 0.5)
    deflection = abs(eq.mid_deflection - exact.mid_deflection(flat)) / flat.length
    load = abs(eq.axial_force / exact.axial_force(flat) - 1.0)
    section.add_table("plate_model_buckling", "Buckling and the large squeeze",
                      ["case", "reference", "debspring", "error"],
                      [["linear buckling load, N (reference_fem BFS)", ref, ours, ours / ref - 1],
                       ["nu = 0, end_ratio 0.5: mid-deflection / L (elastica)",
                        exact.mid_deflection_ratio, eq.mid_deflection / flat.length, deflection],
                       ["nu = 0, end_ratio 0.5: end load, N (elastica)", exact.axial_force(flat),
                        eq.axial_force, load]])
    section.checks.append(tolerances.check("plate.max_buckling_rel_error", "linear",
                                           abs(ours / ref - 1.0)))
    section.checks.append(tolerances.check("plate.max_squeeze_deflection_over_length",
                                           "nu = 0, end_ratio 0.5", deflection))
    section.checks.append(tolerances.check("plate.max_squeeze_load_rel_error",
                                           "nu = 0, end_ratio 0.5", load))


def _convergence(section: Section, tolerances: Tolerances, card: Card, s: dict) -> None:
    ref = ref_plate.plate_frequencies(card, s["cells"], "free", 6)
    errors, last = [], None
    for nx, ny in s["meshes"]:
        last = frequencies(card, nx, ny, "free", 6)
        errors.append(np.abs(last.frequencies / ref.frequencies - 1.0))
    errors = np.array(errors)
    h = 1.0 / np.array([nx - 1 for nx, _ in s["meshes"]], float)
    orders = [float(np.polyfit(np.log(h), np.log(errors[:, k]), 1)[0]) for k in range(6)]
    section.checks.append(tolerances.check("plate.min_fitted_order", "free, modes 1-6",
                                           min(orders)))
    section.text.append("Fitted orders of the free modes: "
                        + ", ".join(f"{p:.2f}" for p in orders) + " (from below, like Morley).")
    fig, axes = plotting.new_figure()
    ax = axes[0, 0]
    for k in range(6):
        ax.loglog(h * card.length, errors[:, k], "o-", label=f"{k + 1}: {ref.labels[k]}")
    ax.set_xlabel("node spacing along the length, m")
    ax.set_ylabel("|f / f_BFS - 1|")
    ax.legend(fontsize=7)
    section.add_figure(plotting.save(fig, section.out_dir / "plate_model_convergence.png"),
                       "Free card: error of the six lowest plate modes by mesh size")
    mesh = last.model.mesh
    points = np.column_stack([mesh.rest, np.zeros(mesh.n_nodes)])
    data = {f"mode_{k + 1}_{last.labels[k]}": last.shapes[k] for k in range(6)}
    path = section.out_dir / "vtk" / "plate_free_modes.vtu"
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, meshio.Mesh(points, [("triangle", mesh.triangles)], point_data=data))
    section.text.append(f"Mode shapes of the finest mesh: `vtk/{path.name}` (one point field "
                        "a mode, warp by scalar to see it).")


def run(section: Section, level: str, tolerances: Tolerances) -> None:
    """Fill ``section`` (see the module docstring)."""
    s = SETTINGS[level]
    card = Card.poker()
    section.text.append(
        "debspring.plate is the card as a 3-D plate: CST membrane and a mid-edge shape "
        "operator with both curvature invariants, so its twist carries (1 - nu). The free "
        "poker card's lowest mode is a twist (66.6 Hz), which no planar beam has.")
    _modes_table(section, tolerances, card, s)
    _navier(section, tolerances, card, s)
    _buckling(section, tolerances, card, s)
    _convergence(section, tolerances, card, s)

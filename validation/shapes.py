"""Static buckled shapes: debspring against the scikit-fem elastica and the elliptic closed form.

The pinned-pinned card is compressed from end_ratio 0.95 to 0.4. debspring's
:func:`debspring.buckle` is compared node by node with the analytic elastica (Timoshenko &
Gere 1961, sec. 2.7) evaluated at the same arclengths and with the FEM elastica of
:mod:`reference_fem.elastica` on a mesh whose nodes sit at the same arclengths (n_nodes - 1
P2 elements), so no interpolation enters the node distance. The FEM-vs-closed-form row is a
check of the references themselves (it would show, e.g., a faulty incomplete elliptic
integral in the closed-form shape).
"""

from __future__ import annotations

import numpy as np

from debspring import Card, buckle
from reference_fem import analytic, elastica
from reference_fem import vtk as ref_vtk

from . import plotting
from .results import Section
from .tolerances import Tolerances
from .vtk_output import PvdEntry, write_polyline, write_pvd

SETTINGS = {
    "quick": dict(n_nodes=51, end_ratios=(0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4)),
    "full": dict(n_nodes=51, end_ratios=tuple(np.round(np.arange(0.95, 0.399, -0.05), 2))),
}


def compare(card: Card, end_ratio: float, n_nodes: int) -> dict:
    """debspring, FEM and closed-form elastica at one end ratio.

    Returns
    -------
    dict
        ``deb``, ``fem`` (equilibria), ``analytic`` (ElasticaSolution), ``shape`` (analytic
        positions at the debspring nodes, m) and the errors: node distances over L, relative
        axial force and bending energy errors.
    """
    eq = buckle(card, n_nodes, end_ratio)
    fem = elastica(card, end_ratio, n_nodes - 1)
    sol = analytic.elastica_solution(end_ratio)
    s = eq.beam.arclength
    shape = analytic.elastica_shape(card, end_ratio, s)
    length = card.length
    p_ref, u_ref = sol.axial_force(card), sol.bending_energy(card)
    return dict(
        deb=eq, fem=fem, analytic=sol, shape=shape, arclength=s,
        node_deb_analytic=float(np.max(np.linalg.norm(eq.positions - shape, axis=1))) / length,
        node_deb_fem=float(np.max(np.linalg.norm(eq.positions - fem.positions, axis=1))) / length,
        node_fem_analytic=float(np.max(np.linalg.norm(fem.positions - shape, axis=1))) / length,
        force_deb=eq.axial_force / p_ref - 1.0, force_fem=fem.axial_force / p_ref - 1.0,
        energy_deb=eq.bending_energy / u_ref - 1.0, energy_fem=fem.bending_energy / u_ref - 1.0,
        mid_deb=float(np.max(eq.positions[:, 1])) / sol.mid_deflection(card) - 1.0,
    )


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with the shape comparison at ``level`` (see :data:`SETTINGS`)."""
    card = card or Card.poker()
    cfg = SETTINGS[level]
    n = cfg["n_nodes"]
    ratios = [float(r) for r in cfg["end_ratios"]]
    results = [compare(card, r, n) for r in ratios]
    section.text.append(
        f"The pinned-pinned poker card ({card.length * 1e3:.1f} mm, EI = {card.EI:.3g} N m^2) "
        f"compressed to chord end_ratio L, {n} debspring nodes, FEM elastica with {n - 1} P2 "
        "elements (nodes at the same arclengths), closed form of Timoshenko & Gere (1961) "
        "sec. 2.7. Node error = max over nodes of |q_i - q(s_i)| / L; force and energy "
        "errors are relative to the closed form.")
    rows = []
    for r, c in zip(ratios, results):
        rows.append([r, c["node_deb_analytic"], c["node_deb_fem"], c["node_fem_analytic"],
                     c["deb"].axial_force, c["fem"].axial_force, c["analytic"].axial_force(card),
                     c["force_deb"], c["force_fem"],
                     c["deb"].bending_energy, c["fem"].bending_energy,
                     c["analytic"].bending_energy(card), c["energy_deb"], c["energy_fem"],
                     c["mid_deb"]])
    section.add_table(
        "shapes_errors", f"Buckled shapes at {n} nodes: errors against the closed form",
        ["end_ratio", "node_err_deb_vs_analytic_over_L", "node_err_deb_vs_fem_over_L",
         "node_err_fem_vs_analytic_over_L", "P_deb_N", "P_fem_N", "P_analytic_N",
         "P_rel_err_deb", "P_rel_err_fem", "U_deb_J", "U_fem_J", "U_analytic_J",
         "U_rel_err_deb", "U_rel_err_fem", "mid_deflection_rel_err_deb"], rows)

    def worst(name: str) -> tuple[float, float]:
        values = [abs(c[name]) for c in results]
        k = int(np.argmax(values))
        return values[k], ratios[k]

    for key, name, what in [
            ("shapes.max_node_error_over_length", "node_deb_analytic", "node distance / L"),
            ("shapes.max_axial_force_rel_error", "force_deb", "|P/P_ref - 1|"),
            ("shapes.max_bending_energy_rel_error", "energy_deb", "|U/U_ref - 1|")]:
        value, at = worst(name)
        section.checks.append(tolerances.check(
            key, f"debspring {n} nodes vs closed form, {what}, worst over end_ratio "
                 f"{ratios[0]:g}..{ratios[-1]:g} (at {at:g})", value))
    ref = max(max(abs(c["node_fem_analytic"]), abs(c["force_fem"]), abs(c["energy_fem"]))
              for c in results)
    section.checks.append(tolerances.check(
        "shapes.max_reference_disagreement",
        f"FEM elastica ({n - 1} P2 elements) vs closed form: worst of node distance / L, "
        "force and energy relative errors", ref))
    _figures(section, card, ratios, results, n)
    _vtk(section, card, ratios, results)


def _figures(section: Section, card: Card, ratios: list[float], results: list[dict],
             n: int) -> None:
    length = card.length
    fig, axes = plotting.new_figure(2, 1, width=6.0, height=4.6)
    ax = axes[0, 0]
    s_fine = np.linspace(0.0, length, 400)
    for r, c in zip(ratios, results):
        fine = analytic.elastica_shape(card, r, s_fine) / length
        line, = ax.plot(fine[:, 0], fine[:, 1], "-", lw=1.0)
        ax.plot(c["fem"].positions[:, 0] / length, c["fem"].positions[:, 1] / length, "--",
                color=line.get_color(), lw=0.8)
        ax.plot(c["deb"].positions[::2, 0] / length, c["deb"].positions[::2, 1] / length, "o",
                ms=2.5, color=line.get_color())
    ax.set_aspect("equal")
    ax.set_xlabel("x / L")
    ax.set_ylabel("y / L")
    ax.set_title("closed form (line), FEM (dashed), debspring (dots)")
    ax = axes[0, 1]
    for r, c in zip(ratios, results):
        err = np.linalg.norm(c["deb"].positions - c["shape"], axis=1) / length
        ax.semilogy(c["arclength"] / length, np.maximum(err, 1e-16), label=f"{r:g}")
    ax.set_xlabel("s / L")
    ax.set_ylabel("|q_i - q(s_i)| / L")
    ax.set_title(f"debspring node error, {n} nodes")
    ax.legend(title="end_ratio", fontsize=7, ncol=2)
    path = plotting.save(fig, section.out_dir / "shapes_overlay.png")
    section.add_figure(path, "Buckled shapes over end_ratio and debspring's node error along "
                             "the card.")
    fig, axes = plotting.new_figure(1, 1)
    ax = axes[0, 0]
    for name, label, style in [("node_deb_analytic", "node distance / L (deb)", "o-"),
                               ("force_deb", "|axial force error| (deb)", "s-"),
                               ("energy_deb", "|bending energy error| (deb)", "^-"),
                               ("node_fem_analytic", "node distance / L (FEM)", "o:"),
                               ("force_fem", "|axial force error| (FEM)", "s:"),
                               ("energy_fem", "|bending energy error| (FEM)", "^:")]:
        ax.semilogy(ratios, [max(abs(c[name]), 1e-16) for c in results], style, label=label,
                    ms=4)
    ax.invert_xaxis()
    ax.set_xlabel("end_ratio (chord / L)")
    ax.set_ylabel("error against the closed form")
    ax.legend(fontsize=7)
    path = plotting.save(fig, section.out_dir / "shapes_errors.png")
    section.add_figure(path, "Errors of debspring and of the FEM elastica against the closed "
                             "form, by end_ratio.")


def _vtk(section: Section, card: Card, ratios: list[float], results: list[dict]) -> None:
    vtk_dir = section.out_dir / "vtk" / "shapes"
    entries = []
    for k, (r, c) in enumerate(zip(ratios, results)):
        tag = f"{r:.2f}".replace(".", "p")
        deb = write_polyline(vtk_dir / f"debspring_{tag}.vtu", c["deb"].positions,
                             {"arclength": c["arclength"],
                              "error_over_L": np.linalg.norm(c["deb"].positions - c["shape"],
                                                             axis=1) / card.length})
        fem = ref_vtk.save_elastica(vtk_dir / f"fem_{tag}.vtu", c["fem"])
        ana = ref_vtk.save_elastica_shape(vtk_dir / f"analytic_{tag}.vtu", card, r)
        entries += [PvdEntry(deb, k, 0, f"debspring end_ratio {r:g}"),
                    PvdEntry(fem, k, 1, f"FEM elastica end_ratio {r:g}"),
                    PvdEntry(ana, k, 2, f"closed form end_ratio {r:g}")]
    section.vtk.append(write_pvd(section.out_dir / "vtk" / "shapes.pvd", entries))

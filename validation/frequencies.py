"""Oscillation frequencies: debspring against the Hermite beam, the Kirchhoff plate and closed forms.

For each support (free, clamped-free, pinned) the lowest in-plane bending frequencies of the
straight card come from :func:`debspring.mode_shapes`, the cubic Hermite FEM
(:mod:`reference_fem.beam`), the Euler-Bernoulli closed forms (Blevins 1979, table 8-1) and
the BFS Kirchhoff plate of the whole card (:mod:`reference_fem.plate`). Plate modes are
matched to beam modes by the overlap of the width-averaged plate deflection with the beam
mode shape; plate modes no beam mode matches (twisting, bending across the width, mixed)
are listed as modes the beam cannot represent.

A sweep of the card's aspect ratio L / b charts the error of the beam (EI and the
plate-strip D b) against the plate's first two length-bending modes: where the beam is
enough and where the plate is needed.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from debspring import Card, mode_shapes
from reference_fem import analytic
from reference_fem import beam as ref_beam
from reference_fem import plate as ref_plate
from reference_fem import vtk as ref_vtk

from . import plotting
from .results import Section
from .tolerances import Tolerances
from .vtk_output import PvdEntry, write_polyline, write_pvd

SUPPORTS = ("free", "clamped-free", "pinned")
#: Overlap above which a plate mode counts as the beam mode it matches (cos of the angle
#: between width-averaged plate shape and beam shape): anticlastic curl alone keeps it > 0.98.
MATCH_OVERLAP = 0.9

SETTINGS = {
    "quick": dict(n_nodes=51, hermite_elements=48, plate_cells=16, plate_count=12,
                  aspects=(0.5, 0.75, 1.0, 1.4, 2.0, 3.0, 4.0, 6.0, 8.0)),
    "full": dict(n_nodes=51, hermite_elements=96, plate_cells=24, plate_count=14,
                 aspects=(0.5, 0.6, 0.75, 0.9, 1.0, 1.2, 1.4, 1.7, 2.0, 2.5, 3.0, 4.0, 5.0,
                          6.0, 8.0, 10.0)),
}


def plate_modes(card: Card, n_cells: int, support: str, count: int) -> ref_plate.PlateModes:
    """Plate modes for a beam support (``pinned``: simply supported short edges, free long
    edges), conforming element."""
    return ref_plate.plate_frequencies(card, n_cells, support, count)


def overlaps(plate: ref_plate.PlateModes, beam_x: np.ndarray, beam_shapes: np.ndarray) -> np.ndarray:
    """|cos| of the angle between each plate mode and each beam mode shape, sampled at the
    plate's vertices (a uniform grid, so plain sums stand for integrals); (n_plate, n_beam)."""
    x = plate.mesh.p[0]
    phi = np.array([np.interp(x, beam_x, shape) for shape in beam_shapes])  # (n_beam, nv)
    w = plate.shapes  # (n_plate, nv)
    num = np.abs(w @ phi.T)
    return num / np.outer(np.linalg.norm(w, axis=1), np.linalg.norm(phi, axis=1))


def compare_support(card: Card, support: str, cfg: dict, count: int = 3) -> dict:
    """All frequencies of one support, with the plate modes matched to beam modes."""
    closed = analytic.beam_frequencies(card, support, count)
    strip = analytic.beam_frequencies(replace(card, stiffness_model="plate-strip"), support,
                                      count)
    deb_f, deb_s, deb_shapes = mode_shapes(card, cfg["n_nodes"], support, count)
    herm = ref_beam.beam_modes(card, cfg["hermite_elements"], support, count)
    plate = plate_modes(card, cfg["plate_cells"], support, cfg["plate_count"])
    ov = overlaps(plate, herm.x, herm.shapes)
    match = [int(np.argmax(ov[:, k])) for k in range(count)]
    return dict(support=support, closed=closed, strip=strip, deb=deb_f, deb_s=deb_s,
                deb_shapes=deb_shapes, hermite=herm, plate=plate, overlap=ov, match=match)


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with the frequency comparison at ``level``."""
    card = card or Card.poker()
    cfg = SETTINGS[level]
    section.text.append(
        f"In-plane bending frequencies of the straight poker card: debspring at "
        f"{cfg['n_nodes']} nodes, Hermite beam FEM with {cfg['hermite_elements']} elements, "
        "Euler-Bernoulli closed forms with EI (Blevins 1979) and with the plate-strip D b, "
        f"and the BFS Kirchhoff plate with {cfg['plate_cells']} cells along the length. "
        "'pinned' for the plate means simply supported short edges and free long edges. "
        f"A plate mode is matched to a beam mode when the overlap of its width-averaged "
        f"shape with the beam mode exceeds {MATCH_OVERLAP}; the plate modes nothing matches "
        "are modes the beam cannot represent.")
    results = {s: compare_support(card, s, cfg) for s in SUPPORTS}
    rows, mode_rows = [], []
    first, higher, herm_err, bracket, unmatched = [], [], [], [], []
    for s, r in results.items():
        pf = r["plate"].frequencies
        for k in range(3):
            j = r["match"][k]
            ok = r["overlap"][j, k] >= MATCH_OVERLAP
            deb_err = r["deb"][k] / r["closed"][k] - 1.0
            h_err = r["hermite"].frequencies[k] / r["closed"][k] - 1.0
            pos = (pf[j] - r["closed"][k]) / (r["strip"][k] - r["closed"][k]) if ok else np.nan
            rows.append([s, k + 1, r["closed"][k], r["strip"][k], r["deb"][k], deb_err,
                         r["hermite"].frequencies[k], h_err,
                         pf[j] if ok else np.nan, r["plate"].labels[j] if ok else "none",
                         float(r["overlap"][j, k]),
                         r["closed"][k] / pf[j] - 1.0 if ok else np.nan, pos])
            (first if k == 0 else higher).append((abs(deb_err), f"{s} mode {k + 1}"))
            herm_err.append((abs(h_err), f"{s} mode {k + 1}"))
            if ok:
                bracket.append((pos, f"{s} mode {k + 1}"))
            else:
                unmatched.append(f"{s} mode {k + 1} (best plate overlap "
                                 f"{r['overlap'][j, k]:.2f}, plate mode {j + 1} at {pf[j]:.1f} Hz)")
        for j, (f, label) in enumerate(zip(pf, r["plate"].labels)):
            k = int(np.argmax(r["overlap"][j]))
            beam_like = r["overlap"][j, k] >= MATCH_OVERLAP
            mode_rows.append([s, j + 1, f, label, float(r["overlap"][j, k]),
                              f"beam mode {k + 1}" if beam_like else
                              f"not representable by the beam ({label})"])
    section.add_table(
        "frequencies", "Bending frequencies (Hz) and relative errors against the EI closed form",
        ["support", "mode", "closed_form_EI_Hz", "closed_form_Db_Hz", "debspring_Hz",
         "debspring_rel_err", "hermite_Hz", "hermite_rel_err", "plate_Hz", "plate_label",
         "plate_overlap", "beam_EI_vs_plate_rel_diff", "plate_position_EI_to_Db"], rows)
    section.add_table(
        "plate_modes", "All plate modes computed, labelled; the beam represents only the "
                       "matched ones",
        ["support", "plate_mode", "Hz", "label", "best_overlap", "beam_counterpart"], mode_rows)
    navier = _navier_check(card, cfg)
    section.add_table("plate_navier", "BFS plate, all four edges simply supported, against "
                                      "Navier's closed form (Leissa 1969)",
                      ["mode", "m", "n", "navier_Hz", "plate_Hz", "rel_err"], navier)

    def worst(items):
        value, case = max(items, key=lambda t: t[0] if np.isfinite(t[0]) else np.inf)
        return value, case

    v, c = worst(first)
    section.checks.append(tolerances.check("frequencies.max_first_mode_rel_error",
                                           f"debspring {cfg['n_nodes']} nodes, worst: {c}", v))
    v, c = worst(higher)
    section.checks.append(tolerances.check("frequencies.max_higher_mode_rel_error",
                                           f"debspring {cfg['n_nodes']} nodes, modes 2-3, "
                                           f"worst: {c}", v))
    v, c = worst(herm_err)
    section.checks.append(tolerances.check("frequencies.max_hermite_rel_error",
                                           f"Hermite {cfg['hermite_elements']} elements, "
                                           f"worst: {c}", v))
    v = max(abs(r[-1]) for r in navier)
    section.checks.append(tolerances.check("frequencies.max_plate_navier_rel_error",
                                           f"BFS {cfg['plate_cells']} cells, first "
                                           f"{len(navier)} modes", v))
    if unmatched:
        section.text.append(
            "Beam modes with no beam-like plate mode (the plate splits them between modes "
            "that mix length and width bending, so only a plate model represents them): "
            + "; ".join(unmatched) + ".")
    low = min(bracket, key=lambda t: t[0])
    high = max(bracket, key=lambda t: t[0])
    section.checks.append(tolerances.check("frequencies.min_plate_bracket_position",
                                           f"plate between EI and D b beams, lowest: {low[1]}",
                                           low[0]))
    section.checks.append(tolerances.check("frequencies.max_plate_bracket_position",
                                           f"plate between EI and D b beams, highest: {high[1]}",
                                           high[0]))
    _bar_figure(section, results)
    _aspect_sweep(section, card, cfg)
    _vtk(section, card, results)


def _navier_check(card: Card, cfg: dict, count: int = 6) -> list[list]:
    nav = analytic.plate_navier_frequencies(card, count)
    fem = ref_plate.plate_frequencies(card, cfg["plate_cells"], "simply-supported", count)
    return [[k + 1, int(nav.orders[k, 0]), int(nav.orders[k, 1]), nav.frequencies[k],
             fem.frequencies[k], fem.frequencies[k] / nav.frequencies[k] - 1.0]
            for k in range(count)]


def _bar_figure(section: Section, results: dict) -> None:
    fig, axes = plotting.new_figure(3, 1, width=4.6, height=4.2)
    for ax, (s, r) in zip(axes[0], results.items()):
        for k in range(3):
            ax.semilogy([k + 1 - 0.1], [abs(r["deb"][k] / r["closed"][k] - 1)], "o", color="C0",
                        label="debspring" if k == 0 else None)
            ax.semilogy([k + 1], [max(abs(r["hermite"].frequencies[k] / r["closed"][k] - 1),
                                      1e-16)], "s", color="C1", label="Hermite" if k == 0 else None)
            j = r["match"][k]
            if r["overlap"][j, k] >= MATCH_OVERLAP:
                ax.semilogy([k + 1 + 0.1], [abs(r["plate"].frequencies[j] / r["closed"][k] - 1)],
                            "^", color="C2", label="plate vs EI beam" if k == 0 else None)
        ax.set_xticks([1, 2, 3])
        ax.set_xlabel("mode")
        ax.set_title(s)
        ax.set_ylabel("|f / f_closed(EI) - 1|")
        ax.legend(fontsize=7)
    path = plotting.save(fig, section.out_dir / "frequencies_errors.png")
    section.add_figure(path, "Relative frequency differences against the EI closed form, "
                             "per support.")


def _aspect_sweep(section: Section, base: Card, cfg: dict) -> None:
    rows = []
    curves = {}
    for support in ("free", "clamped-free", "pinned"):
        for aspect in cfg["aspects"]:
            card = replace(base, width=base.length / aspect)
            herm = ref_beam.beam_modes(card, 32, support, 2)
            plate = plate_modes(card, cfg["plate_cells"], support, cfg["plate_count"])
            ov = overlaps(plate, herm.x, herm.shapes)
            closed = analytic.beam_frequencies(card, support, 2)
            strip = analytic.beam_frequencies(replace(card, stiffness_model="plate-strip"),
                                              support, 2)
            row = [support, aspect, card.width]
            for k in range(2):
                j = int(np.argmax(ov[:, k]))
                ok = ov[j, k] >= MATCH_OVERLAP
                fp = plate.frequencies[j] if ok else np.nan
                row += [fp, float(ov[j, k]), closed[k] / fp - 1.0, strip[k] / fp - 1.0]
                curves.setdefault((support, k), []).append((aspect, closed[k] / fp - 1.0,
                                                            strip[k] / fp - 1.0))
            beam_like = ov.max(axis=1) >= MATCH_OVERLAP
            other = np.flatnonzero(~beam_like)
            first_beam = plate.frequencies[int(np.argmax(ov[:, 0]))]
            if other.size:
                j = int(other[0])
                row += [plate.frequencies[j], plate.labels[j], plate.frequencies[j] / first_beam]
            else:
                row += [np.nan, "none", np.nan]
            rows.append(row)
    section.add_table(
        "aspect_ratio_sweep", "Beam against plate over the aspect ratio L / b (length fixed)",
        ["support", "L_over_b", "width_m", "plate_mode1_Hz", "overlap1", "beam_EI_err1",
         "beam_Db_err1", "plate_mode2_Hz", "overlap2", "beam_EI_err2", "beam_Db_err2",
         "lowest_non_beam_Hz", "lowest_non_beam_label", "lowest_non_beam_over_first_bending"],
        rows)
    fig, axes = plotting.new_figure(2, 1, width=6.0, height=4.6)
    ax = axes[0, 0]
    colors = {"free": "C0", "clamped-free": "C1", "pinned": "C2"}
    for (support, k), pts in curves.items():
        a = np.array(pts, float)
        ax.loglog(a[:, 0], np.abs(a[:, 1]), "o-" if k == 0 else "o--", color=colors[support],
                  ms=3, label=f"{support} mode {k + 1}, EI")
        if k == 0:
            ax.loglog(a[:, 0], np.abs(a[:, 2]), "x:", color=colors[support], ms=4,
                      label=f"{support} mode 1, D b")
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.axvline(base.length / base.width, color="gray", lw=0.8)
    ax.text(base.length / base.width, ax.get_ylim()[1], " poker card", va="top", fontsize=7)
    ax.set_xlabel("aspect ratio L / b")
    ax.set_ylabel("|f_beam / f_plate - 1|")
    ax.set_title("beam error against the plate (1% line: beam enough below it)")
    ax.legend(fontsize=6)
    ax = axes[0, 1]
    for support in ("free", "clamped-free", "pinned"):
        pts = [(r[1], r[-1]) for r in rows if r[0] == support]
        a = np.array(pts, float)
        ax.semilogx(a[:, 0], a[:, 1], "o-", color=colors[support], ms=3, label=support)
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.axvline(base.length / base.width, color="gray", lw=0.8)
    ax.set_xlabel("aspect ratio L / b")
    ax.set_ylabel("lowest non-beam plate mode / first bending mode")
    ax.set_title("below 1: the card's lowest mode is one the beam lacks")
    ax.legend(fontsize=7)
    path = plotting.save(fig, section.out_dir / "frequencies_aspect_ratio.png")
    section.add_figure(path, "Where a plate model is needed: beam-vs-plate frequency error and "
                             "the lowest plate mode a beam cannot represent, against L / b.")


def _vtk(section: Section, card: Card, results: dict) -> None:
    vtk_dir = section.out_dir / "vtk" / "frequencies"
    for s, r in results.items():
        tag = s.replace("-", "_")
        herm = ref_vtk.save_beam_modes(vtk_dir / f"hermite_{tag}.vtu", r["hermite"])
        plate = ref_vtk.save_plate_modes(vtk_dir / f"plate_{tag}.vtu", r["plate"])
        entries = []
        for k in range(len(r["deb"])):
            # drawn displaced by 5% L so the shape shows without a warp filter
            pos = np.column_stack([r["deb_s"], 0.05 * card.length * r["deb_shapes"][k]])
            deb = write_polyline(vtk_dir / f"debspring_{tag}_mode{k + 1}.vtu", pos,
                                 {"mode": r["deb_shapes"][k],
                                  "frequency_Hz": np.full(len(pos), r["deb"][k])})
            entries += [PvdEntry(deb, k + 1, 0, f"debspring mode {k + 1}"),
                        PvdEntry(herm, k + 1, 1, "Hermite modes (mode_i arrays)"),
                        PvdEntry(plate, k + 1, 2, "plate modes (mode_i arrays)")]
        section.vtk.append(write_pvd(section.out_dir / "vtk" / f"frequencies_{tag}.pvd", entries))

"""How the ejection speed depends on the bend and the stiffness: two sweeps on dask.

Run: python examples/sweep_bend.py --out sweeps --workers 2 [--cards 1]

Sweeps hand.end_to_end_ratio over 0.80-0.95 (8 values) and card.youngs_modulus over
3-5 GPa (5 values) of the default scene (a rerun skips the points done), then fits card 1's
ejection speed v (m/s) by least squares on log-log axes against the bend 1 - d/L, the
bending energy U (J) of the closed-form elastica at that chord (Timoshenko & Gere 1961,
sec. 2.7: U = 8 EI K (E - (1 - m) K) / L) and the modulus E (Pa); and prints the share
of U that leaves as card 1's kinetic energy, m v^2 / 2 / U.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from debspring import load_scene
from debspring.sweep import sweep
from reference_fem.analytic import elastica_solution


def power_law(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(exponent p, prefactor a, largest relative misfit) of y = a x^p, least squares in logs."""
    p, log_a = np.polyfit(np.log(x), np.log(y), 1)
    misfit = float(np.max(np.abs(np.exp(log_a) * x**p / y - 1.0)))
    return float(p), float(np.exp(log_a)), misfit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="sweeps")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cards", type=int, default=None, help="override deck.n_cards")
    args = ap.parse_args()
    scene = load_scene("default")
    if args.cards is not None:
        scene = scene.replace(deck={"n_cards": args.cards})
    card = scene.card.card()
    mass = card.density * card.length * card.width * card.thickness
    bend = sweep(scene, ["hand.end_to_end_ratio=0.80:0.95:8"], os.path.join(args.out, "bend"),
                 workers=args.workers)
    stiff = sweep(scene, ["card.youngs_modulus=3e9:5e9:5"], os.path.join(args.out, "stiffness"),
                  workers=args.workers)
    ratio = np.array(bend.column("hand.end_to_end_ratio"))
    v = np.array(bend.column("card1.ejection_speed"), float)
    energy = np.array([elastica_solution(r).bending_energy(card) for r in ratio])
    print("| d/L | 1 - d/L | U elastica, mJ | v card 1, m/s | m v^2/2 / U | cards' v, m/s "
          "| wall, s |")
    print("|---|---|---|---|---|---|---|")
    for i, row in enumerate(bend.rows):
        speeds = [row.get(f"card{k}.ejection_speed") for k in range(1, scene.deck.n_cards + 1)]
        print(f"| {ratio[i]:.4f} | {1 - ratio[i]:.4f} | {energy[i] * 1e3:.3f} | {v[i]:.4f} | "
              f"{0.5 * mass * v[i]**2 / energy[i]:.3f} | "
              + ", ".join("-" if s is None else f"{s:.3f}" for s in speeds)
              + f" | {row['wall_time_s']:.1f} |")
    ok = np.isfinite(v) & (v > 0.05)   # a card that drops out of the hand has no spring speed
    for name, x in (("1 - d/L", 1.0 - ratio), ("U", energy)):
        p, a, misfit = power_law(x[ok], v[ok])
        print(f"v = {a:.4g} ({name})^{p:.3f}   over {ok.sum()} points, largest misfit {misfit:.1%}")
    modulus = np.array(stiff.column("card.youngs_modulus"))
    vs = np.array(stiff.column("card1.ejection_speed"), float)
    print("\n| E, GPa | v card 1, m/s | m v^2/2 / U | wall, s |")
    print("|---|---|---|---|")
    for i, row in enumerate(stiff.rows):
        u = elastica_solution(scene.hand.end_to_end_ratio).bending_energy(
            scene.replace(card={"youngs_modulus": modulus[i]}).card.card())
        print(f"| {modulus[i] / 1e9:.2f} | {vs[i]:.4f} | {0.5 * mass * vs[i]**2 / u:.3f} | "
              f"{row['wall_time_s']:.1f} |")
    ok = np.isfinite(vs) & (vs > 0.05)
    p, a, misfit = power_law(modulus[ok], vs[ok])
    print(f"v = {a:.4g} E^{p:.3f}   over {ok.sum()} points, largest misfit {misfit:.1%}")


if __name__ == "__main__":
    main()

"""Buckle a poker card to 90 % of its length, check it against the elastica, let it go.

Run: python examples/buckle_and_release.py
"""

import numpy as np

from debspring import Card, buckle, frequencies, release
from reference_fem.analytic import elastica_shape, elastica_solution

card = Card.poker()
bow = buckle(card, n_nodes=51, end_ratio=0.9)
exact = elastica_solution(0.9)
shape_error = np.max(np.linalg.norm(bow.positions - elastica_shape(card, 0.9, bow.beam.arclength), axis=1))
print(f"end load {bow.axial_force:.5f} N (elastica {exact.axial_force(card):.5f} N)")
print(f"bending energy {bow.bending_energy * 1e6:.3f} uJ (elastica {exact.bending_energy(card) * 1e6:.3f} uJ)")
print(f"largest node distance from the elastica {shape_error / card.length:.2e} L")

period = 1.0 / frequencies(card, 51, "free", 1)[0]
trajectory = release(bow, duration=5 * period, dt=period / 50, integrator="energy-midpoint")
drift = np.max(np.abs(trajectory.total_energy / bow.elastic_energy - 1.0))
print(f"released for 5 periods of {period * 1e3:.2f} ms: energy drift {drift:.1e}, "
      f"peak kinetic energy {trajectory.kinetic_energy.max() * 1e6:.3f} uJ")

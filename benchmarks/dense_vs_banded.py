"""debspring's own Newton solver with a banded and with a dense linear solve (issue 6, item 4).

py-dismech solves a dense Jacobian with ``numpy.linalg.solve`` every Newton iteration
(5.4 ms a step at 51 nodes on these machines, DESIGN.md sec. 6). Rather than compare with
another code, the same debspring step is run both ways: ``linear_solver="banded"`` (LAPACK
gbsv on the 11-diagonal band, O(N)) and ``linear_solver="dense"`` (the band expanded to an
N x N matrix and ``numpy.linalg.solve``, O(N^3) with BLAS pinned to one thread). Everything
else in the step is identical, so the ratio is the price of the dense solve alone.

The scheme is implicit Euler, py-dismech's. The two variants are timed in alternating
repeats so drifts of a shared machine hit both alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .scaling import ScalingRow, measure

#: Node counts of the issue.
NODE_COUNTS = (51, 501)
#: py-dismech's anchor: dense-solve implicit Euler at 51 nodes, s per step (DESIGN.md sec. 6).
PY_DISMECH_51 = 5.4e-3


@dataclass(frozen=True)
class DenseRow:
    """Banded and dense timings of one node count."""

    n_nodes: int
    banded: ScalingRow
    dense: ScalingRow

    @property
    def ratio_step(self) -> float:
        """Dense over banded time per step (-)."""
        return self.dense.per_step.median / self.banded.per_step.median

    @property
    def ratio_iteration(self) -> float:
        """Dense over banded time per Newton iteration (-)."""
        return self.dense.per_iteration.median / self.banded.per_iteration.median


def run(node_counts: Sequence[int] = NODE_COUNTS, integrator: str = "implicit-euler",
        rounds: int = 3, repeats: int = 3, min_block: float = 0.25) -> list[DenseRow]:
    """Alternate ``rounds`` banded and dense measurements at each node count and keep, for
    each solver, the round with the median time per step."""
    rows = []
    for n in node_counts:
        banded, dense = [], []
        for _ in range(rounds):
            banded.append(measure(n, integrator, repeats=repeats, min_block=min_block,
                                  linear_solver="banded", instrument=False))
            dense.append(measure(n, integrator, repeats=repeats, min_block=min_block,
                                 linear_solver="dense", instrument=False))
        rows.append(DenseRow(n, _median_row(banded), _median_row(dense)))
    return rows


def _median_row(rows: list[ScalingRow]) -> ScalingRow:
    return sorted(rows, key=lambda r: r.per_step.median)[len(rows) // 2]

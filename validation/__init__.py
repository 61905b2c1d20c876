"""validation: how right and how fast debspring is against reference_fem and closed forms.

Run ``python -m validation report --out DIR --level quick|full`` for the whole report
(DIR/index.html, DIR/report.md, PNG, CSV, DIR/vtk/*.pvd), or
``python -m validation converge --quantity QUANTITY --nodes 11 21 41 81`` for one
convergence study.

Modules, one comparison each: :mod:`~validation.shapes` (static buckled shapes),
:mod:`~validation.frequencies` (oscillation frequencies, beam vs plate),
:mod:`~validation.energy` (release energy), :mod:`~validation.convergence` (by node count),
:mod:`~validation.pareto` (accuracy against speed), :mod:`~validation.stability` (where
methods fail); :mod:`~validation.report` writes the report, :mod:`~validation.tolerances`
reads ``tolerances.toml``, :mod:`~validation.vtk_output` writes VTK.

Importing this package imports no numerics, so ``python -m validation`` can pin BLAS
threads before NumPy loads.
"""

__all__ = ["build_report"]


def build_report(*args, **kwargs):
    """See :func:`validation.report.build_report`."""
    from .report import build_report as _build
    return _build(*args, **kwargs)

"""debspring's performance benchmarks (issue 6): run ``python -m benchmarks``.

Modules: :mod:`~benchmarks.scaling` (cost per Newton iteration and step against the node
count), :mod:`~benchmarks.dense_vs_banded` (the dense-solve approach of py-dismech),
:mod:`~benchmarks.pyelastica_cantilever` (PyElastica side by side, against
:mod:`~benchmarks.modal_reference`), :mod:`~benchmarks.scenes` (whole scenes),
:mod:`~benchmarks.machine` (what it ran on), :mod:`~benchmarks.report` (tables, CSV, charts).

This file imports nothing on purpose: ``python -m benchmarks`` must pin the BLAS thread
count before numpy is first imported (see ``__main__``).
"""

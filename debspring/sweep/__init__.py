"""Parameter sweeps of the card spring on dask.distributed.

``sweep(scene, {"hand.end_to_end_ratio": "0.80:0.95:8"}, out="sweep")`` runs every point
as one task on a LocalCluster (one process a core, one thread each, BLAS on one thread) or
on the cluster of ``scheduler=``; writes ``results.parquet``, ``results.csv``, charts and
``index.html`` into ``out``; and reruns only the points not done. The command line:
``debspring sweep SCENE --vary KEY=SPEC ... --out DIR [--zip] [--workers N]
[--scheduler ADDRESS] [--keep-runs]``.

Modules: :mod:`.spec` (what varies, the points), :mod:`.store` (hashes, point records,
the table), :mod:`.executor` (dask), :mod:`.run` (the sweep), :mod:`.charts`,
:mod:`.page` (index.html), :mod:`.cli`. Needs the ``sweep`` extra (dask.distributed,
pyarrow); importing this package imports neither.
"""

from .executor import Executor
from .run import SweepResult, plan, point_task, run_point, sweep
from .spec import Point, Vary, build_points, parse_option, parse_vary
from .store import scene_hash

__all__ = ["sweep", "SweepResult", "Executor", "plan", "run_point", "point_task", "Point",
           "Vary", "build_points", "parse_vary", "parse_option", "scene_hash"]

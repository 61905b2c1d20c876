"""``sweep(scene, vary, out)``: every point of a parameter sweep as one dask task.

A point runs ``card_spring(point_scene, out=<its folder or None>, progress=False,
render=False)`` on a worker and returns ``result.summary()``; the client writes each
finished point at once (:mod:`debspring.sweep.store`), so a stop loses only the points in
flight, and a rerun of the same sweep into the same folder runs only the points not done.
A point that fails is a row with its status and message and the others go on:

========== =================================================================================
status     meaning
========== =================================================================================
ok         the run ended
stopped    the run stopped at a wall-clock limit (the summary's own status)
failed     a ConvergenceError or SpringError mid-way (the partial summary is kept), or a
           summary whose own status is "failed"
invalid    ValueError: a scene the engine refuses before it runs
worker-died dask gave the task up: every worker that ran it died (``allowed_failures``)
error      any other exception, after dask's ``retries``
========== =================================================================================
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..scene import Scene, load_scene
from .executor import Executor
from .spec import Point, Vary, build_points, parse_option, parse_vary
from .store import FINAL_STATUSES, PointStore, row, scene_hash, write_tables

#: Signature of a point's runner: (scene, output folder or None) -> summary dict.
Runner = Callable[[Scene, "str | None"], dict]


def run_point(scene: Scene, out: str | None, wall_limit: float | None = None) -> dict:
    """The default runner: the card spring of ``scene``, its summary (summary.json's dict);
    a run past ``wall_limit`` wall-clock seconds stops there (status "stopped")."""
    from .. import card_spring
    return card_spring(scene, out=out, progress=False, render=False,
                       wall_limit=wall_limit).summary()


def point_task(runner: Runner, scene: Scene, out: str | None) -> dict[str, Any]:
    """One point, on a worker: its status, message, wall time (s) and summary.

    The expected failures of a scene (ConvergenceError, SpringError, ValueError) are a
    result; anything else propagates, for dask to retry.
    """
    from ..errors import ConvergenceError
    from ..spring import SpringError
    start = time.perf_counter()
    summary: dict | None = None
    try:
        summary = runner(scene, out)
        status = summary.get("status") if summary.get("status") in FINAL_STATUSES else "ok"
        message = str(summary.get("message") or "")
    except SpringError as exc:
        status, message = "failed", f"SpringError: {exc}"
        summary = exc.partial.summary() if exc.partial is not None else None
    except ConvergenceError as exc:
        status, message = "failed", f"ConvergenceError: {exc}"
    except ValueError as exc:
        status, message = "invalid", f"{type(exc).__name__}: {exc}"
    if summary is not None:
        summary = {k: v for k, v in summary.items() if k != "parameters"}
    return dict(status=status, message=message, wall_time_s=time.perf_counter() - start,
                summary=summary, worker_pid=os.getpid())


@dataclass
class SweepResult:
    """What a sweep produced: the table rows (one per point, in point order) and files."""

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    files: dict[str, Path] = field(default_factory=dict)

    def column(self, name: str) -> list[Any]:
        """One column of the table, in point order (None where a point has no value)."""
        return [r.get(name) for r in self.rows]


def _varies(vary: Mapping[str, Any] | Sequence[str] | Sequence[Vary]) -> list[Vary]:
    if isinstance(vary, Mapping):
        return [parse_vary(k, v) for k, v in vary.items()]
    if isinstance(vary, str):
        return [parse_option(vary)]
    return [v if isinstance(v, Vary) else parse_option(v) for v in vary]


def plan(scene: Scene | str | os.PathLike, vary, zipped: bool = False) -> list[Point]:
    """Parse ``vary`` and build every point's scene (all validation, no task)."""
    base = scene if isinstance(scene, Scene) else load_scene(scene)
    return build_points(base, _varies(vary), zipped)


def sweep(scene: Scene | str | os.PathLike, vary: Mapping[str, Any] | Sequence[str],
          out: str | os.PathLike, *, zipped: bool = False, workers: int | None = None,
          scheduler: str | None = None, keep_runs: bool = False, retries: int = 1,
          allowed_failures: int | None = None, wall_limit: float | None = None,
          runner: Runner = run_point, charts: bool = True,
          progress: bool = True) -> SweepResult:
    """Run a parameter sweep of a card spring scene on dask.distributed.

    Parameters
    ----------
    scene : Scene, or a TOML path or built-in name ("default", "quick", "paper")
    vary : {"section.key": SPEC or values}, or ["section.key=SPEC", ...]
        SPEC: ``a,b,c``, ``LO:HI:N`` (linear) or ``LO:HI:N:log``; see :mod:`.spec`.
    out : folder for results.parquet, results.csv, the charts, index.html, points/
    zipped : pair the keys' values (i-th with i-th) instead of the grid of combinations
    workers : processes of the LocalCluster (default: os.cpu_count(), at most one per point)
    scheduler : address of a running dask scheduler to use instead of a LocalCluster
    keep_runs : keep each point's full output in ``out/runs/<hash>/`` (a cluster's workers
        must see ``out`` then, e.g. on a shared filesystem)
    retries : dask retries of a task that raised an unexpected exception
    allowed_failures : LocalCluster only: dying workers a task may take with it (dask's
        default 3); past that its row is status "worker-died"
    wall_limit : wall-clock seconds after which a point's run stops (status "stopped",
        its summary so far kept; a rerun with a longer limit runs it again)
    runner : function (scene, out or None) -> summary dict run for each point, importable
        by the workers (default :func:`run_point`; ``wall_limit`` needs that one)
    charts : write the PNG charts and index.html
    progress : a progress bar over the points

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        Before any task starts, naming the ``--vary`` key: an unknown key, an empty or
        malformed range, a value the scene refuses; or bad ``workers`` / ``scheduler``.
    """
    points = plan(scene, vary, zipped)
    if wall_limit is not None:
        if not (isinstance(wall_limit, (int, float)) and wall_limit > 0):
            raise ValueError(f"wall_limit must be a number of seconds > 0, got {wall_limit!r}")
        if runner is not run_point:
            raise ValueError("wall_limit is passed to the default runner only; give the "
                             "runner its own limit")
        runner = functools.partial(run_point, wall_limit=float(wall_limit))
    executor = Executor(workers if workers is not None or scheduler is not None
                        else _default_workers(len(points)), scheduler, allowed_failures)
    out_dir = Path(out).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    store = PointStore(out_dir)
    keys = [scene_hash(p.scene) for p in points]
    run_dirs = [out_dir / "runs" / k[:16] if keep_runs else None for k in keys]
    todo = [i for i, k in enumerate(keys) if not store.done(k, run_dirs[i], wall_limit)]
    ran = 0
    try:
        if todo:
            ran = _run(executor, points, keys, run_dirs, todo, store, runner, retries, progress,
                       wall_limit)
    except BaseException:        # a stop (Ctrl-C) or a lost scheduler: the table of what is done
        collect(out_dir, points, keys, store, charts=False)
        raise
    result = collect(out_dir, points, keys, store, charts=charts, grid=not zipped)
    result.ran, result.skipped = ran, len(points) - len(todo)
    return result


def _default_workers(n_points: int) -> int:
    return max(1, min(os.cpu_count() or 1, n_points))


def _run(executor: Executor, points: list[Point], keys: list[str], run_dirs: list,
         todo: list[int], store: PointStore, runner: Runner, retries: int,
         progress: bool, wall_limit: float | None) -> int:
    from tqdm import tqdm
    jobs = [(runner, points[i].scene, None if run_dirs[i] is None else str(run_dirs[i]))
            for i in todo]
    done = 0
    with executor, tqdm(total=len(todo), desc="sweep", disable=not progress) as bar:
        for j, value, error in executor.as_completed(point_task, jobs, retries=retries):
            i = todo[j]
            if error is not None:
                value = dict(status=_error_status(error), message=f"{type(error).__name__}: "
                             f"{error}", wall_time_s=None, summary=None, worker_pid=None)
            record = dict(value, hash=keys[i], index=i, params=points[i].params,
                          wall_limit=wall_limit, scene=points[i].scene.to_dict())
            if run_dirs[i] is not None:
                record["run_dir"] = str(run_dirs[i].relative_to(store.dir.parent))
            store.save(keys[i], record)
            done += 1
            bar.update()
    return done


def _error_status(error: BaseException) -> str:
    try:
        from distributed import KilledWorker
    except ImportError:  # pragma: no cover - the serial path raised it
        return "error"
    return "worker-died" if isinstance(error, KilledWorker) else "error"


def collect(out_dir: Path, points: list[Point], keys: list[str], store: PointStore,
            charts: bool = True, grid: bool = True) -> SweepResult:
    """The table (and charts, index.html) of every point of this sweep found in ``out_dir``."""
    rows = []
    for p, k in zip(points, keys):
        record = store.load(k)
        if record is None:
            continue
        r = row(p.index, p.params, record)
        if record.get("run_dir"):
            r["run_dir"] = record["run_dir"]
        rows.append(r)
    files: dict[str, Path] = {}
    if rows:
        files["csv"], files["parquet"] = write_tables(out_dir, rows)
    if charts and rows:
        from .charts import write_charts
        from .page import write_index
        varied = list(points[0].params)
        figures = write_charts(out_dir, rows, varied, grid)
        files["index"] = write_index(out_dir, rows, varied, figures, len(points))
    return SweepResult(out_dir, rows, 0, 0, files)

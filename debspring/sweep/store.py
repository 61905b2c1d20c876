"""A sweep's results on disk: one JSON per point, keyed by its scene's hash, and the table.

Each finished point is written at once as ``DIR/points/<hash>.json`` (written to a
temporary name, then renamed, so a stop leaves either the whole file or none); a rerun of
the same sweep finds the points already done by their hash and skips them. The hash is
SHA-256 of the point's full scene (its name and every key of every section, as
``Scene.to_dict``; not the file it was read from) as canonical JSON, whose floats are
written exactly (shortest round-trip ``repr``): the same scene reached by another sweep
is found too.

The table ``results.parquet`` / ``results.csv`` has one row per point: its index, the
varied values, status, message, wall time (s), the hash, the run's summary observables
and those of every card (``card1.ejection_speed``, m/s; ...; SI units as in summary.json).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..scene import Scene

#: Statuses a rerun does not repeat: the run ended, or the scene itself failed (the same
#: scene fails again). "worker-died" (dask gave up on a task that kept killing its worker)
#: and "error" (an unexpected exception, after dask's retries) are run again.
FINAL_STATUSES = ("ok", "stopped", "failed", "invalid")
#: Run-level observables of the summary copied into the table.
RUN_FIELDS = ("simulated_time_s", "steps", "energy_closure", "input_work_J",
              "max_ground_penetration_m", "max_card_penetration_m", "unresolved_steps",
              "deep_contact_steps")
PHASE_ONE_FIELDS = ("settle_time_s", "end_to_end_error", "feed_forward_N")
#: Per-card observables (the rest centre is split into x and y, m).
CARD_FIELDS = ("release_time", "leave_time", "ejection_speed", "ejection_angle",
               "first_ground_time", "first_ground_x", "landed_on", "rest_time",
               "rest_center_x", "rest_center_y", "rest_angle", "rest_speed")


def scene_hash(scene: Scene) -> str:
    """SHA-256 (hex) of the scene's every parameter, in canonical JSON."""
    data = scene.to_dict()
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class PointStore:
    """The ``points/`` folder of a sweep directory."""

    def __init__(self, out_dir: str | os.PathLike) -> None:
        self.dir = Path(out_dir) / "points"

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def load(self, key: str) -> dict[str, Any] | None:
        """The stored record of a point, or None (absent or unreadable)."""
        try:
            return json.loads(self.path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def done(self, key: str, need_run_dir: Path | None = None,
             wall_limit: float | None = None) -> bool:
        """True when the point has a final record; with ``need_run_dir`` (--keep-runs), a
        run that ended must also have its full output there (a failed one may have none).
        A run stopped at a wall-clock limit is done unless ``wall_limit`` (s, None: none)
        is longer than the one it had."""
        record = self.load(key)
        if record is None or record.get("status") not in FINAL_STATUSES:
            return False
        if record["status"] == "stopped" and _longer(wall_limit, record.get("wall_limit")):
            return False
        if need_run_dir is None or record["status"] not in ("ok", "stopped"):
            return True
        return (need_run_dir / "summary.json").is_file()

    def save(self, key: str, record: Mapping[str, Any]) -> Path:
        """Write a point's record atomically (temporary file, then rename)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.path(key)
        tmp = path.with_suffix(f".json.tmp{os.getpid()}")
        tmp.write_text(json.dumps(record, indent=1, default=_jsonable), encoding="utf-8")
        os.replace(tmp, path)
        return path


def _longer(limit: float | None, than: float | None) -> bool:
    """True when wall-clock limit ``limit`` exceeds ``than`` (None: no limit)."""
    if limit is None:
        return than is not None
    return than is not None and limit > than


def _jsonable(x: Any) -> Any:
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def row(index: int, params: Mapping[str, Any], record: Mapping[str, Any]) -> dict[str, Any]:
    """One table row: the point's index and varied values in this sweep, and its record
    (which another sweep that reached the same scene may have written)."""
    out: dict[str, Any] = {"point": index}
    out.update(params)
    out.update(status=record["status"], message=record.get("message", ""),
               wall_time_s=record.get("wall_time_s"), scene_hash=record["hash"])
    summary = record.get("summary") or {}
    for name in RUN_FIELDS:
        out[name] = summary.get(name)
    phase = summary.get("phase_one") or {}
    for name in PHASE_ONE_FIELDS:
        out[f"phase_one.{name}"] = phase.get(name)
    for card in summary.get("cards", []):
        prefix = f"card{card['index'] + 1}."
        center = card.get("rest_center") or (None, None)
        values = dict(card, rest_center_x=center[0], rest_center_y=center[1])
        for name in CARD_FIELDS:
            out[prefix + name] = values.get(name)
        for name, value in (card.get("energy") or {}).items():
            out[f"{prefix}energy.{name}_J"] = value
    return out


def columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every column, in first-seen order (cards with more entries extend the table)."""
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def write_tables(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> tuple[Path, Path]:
    """``results.csv`` and ``results.parquet`` of the rows; returns their paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    cols = columns(rows)
    csv_path = out_dir / "results.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for r in rows:
            writer.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    table = pa.table({c: _column(c, [r.get(c) for r in rows]) for c in cols})
    parquet_path = out_dir / "results.parquet"
    pq.write_table(table, parquet_path)
    return csv_path, parquet_path


def _column(name: str, values: list[Any]):
    """A pyarrow array of one column: numbers as float64 unless all are integers."""
    import pyarrow as pa
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, pa.int64())
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([None if v is None else str(v) for v in values], pa.string())

"""Description of the machine a benchmark ran on: CPU, cores, memory, library versions, BLAS.

Timings mean little without it; every report and CSV directory carries this description.
"""

from __future__ import annotations

import os
import platform
import sys


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("MemTotal"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return None


def _version(distribution: str) -> str:
    """Installed version of a distribution, from its metadata (PyElastica's module has no
    ``__version__``); importing is not needed."""
    from importlib import metadata
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "not installed"


def blas_info() -> list[dict[str, str]]:
    """The BLAS/OpenMP thread pools numpy and scipy loaded, as threadpoolctl reports them
    (empty when threadpoolctl is not installed)."""
    try:
        import threadpoolctl
    except ImportError:
        return []
    import numpy  # noqa: F401  (load the pools first: threadpoolctl lists loaded ones only)
    import scipy.linalg  # noqa: F401
    return [{k: str(v) for k, v in pool.items()
             if k in ("user_api", "internal_api", "version", "num_threads", "filepath")}
            for pool in threadpoolctl.threadpool_info()]


def describe() -> dict[str, object]:
    """A JSON-ready description of the machine and software stack."""
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    info: dict[str, object] = {
        "cpu": _cpu_model(),
        "logical_cores": os.cpu_count(),
        "cores_available": affinity,
        "memory_gib": None if _memory_gib() is None else round(_memory_gib(), 1),
        "os": platform.platform(),
        "python": sys.version.split()[0],
        "debspring": _version("debspring"),
        "numpy": _version("numpy"),
        "scipy": _version("scipy"),
        "pyelastica": _version("pyelastica"),
        "numba": _version("numba"),
        "thread_env": {k: os.environ.get(k, "unset") for k in
                       ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                        "NUMBA_NUM_THREADS")},
        "blas": blas_info(),
    }
    return info


def summary_lines(info: dict[str, object]) -> list[str]:
    """Human-readable lines of :func:`describe`'s result."""
    lines = [f"CPU      {info['cpu']}, {info['logical_cores']} logical cores "
             f"({info['cores_available']} available), {info['memory_gib']} GiB",
             f"OS       {info['os']}, Python {info['python']}",
             f"debspring {info['debspring']}, numpy {info['numpy']}, scipy {info['scipy']}, pyelastica {info['pyelastica']}, "
             f"numba {info['numba']}",
             "threads  " + ", ".join(f"{k}={v}" for k, v in info["thread_env"].items())]  # type: ignore[union-attr]
    pools = info["blas"]
    if pools:
        for pool in pools:  # type: ignore[union-attr]
            lines.append(f"BLAS     {pool.get('internal_api', pool.get('user_api'))} "
                         f"{pool.get('version', '')}: num_threads={pool.get('num_threads')}")
    else:
        lines.append("BLAS     threadpoolctl not installed: thread pools not inspected")
    return lines

"""Pin every thread pool a stage uses (BLAS/OpenMP, numba, torch) to the stage's threads: 1, or the param
`stage_threads` for a parallel stage.

The count comes from ROADSENSE_THREADS, which Snakemake sets to the threads it grants the job and dvc.yaml
to 1 for a 1-thread stage; else (a parallel stage under DVC, or by hand) from the composed config's
`stage_threads`, which is also what Snakemake grants. The same count under both tools is what makes their
results identical (a reduction split over another number of threads rounds differently) and keeps a
1-thread stage from taking every core. It also reports what the stage used: its pools' sizes and its CPU time."""

from __future__ import annotations

import os
import re
import sys

ENV_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def count(default: int) -> int:
    """ROADSENSE_THREADS, else `default` (the stage's count from the config: `dag.Stage.thread_count`)."""
    raw = os.environ.get("ROADSENSE_THREADS", "")
    if not raw:
        return default
    if not raw.isdigit() or int(raw) < 1:
        from .io import InputError

        raise InputError(f"ROADSENSE_THREADS = {raw!r}: expected a positive integer")
    return int(raw)


def pin(n: int) -> None:
    """Before the stage imports its libraries: the env vars size the pools of those not loaded yet
    (numba reads NUMBA_NUM_THREADS once, at import); loaded ones are limited directly."""
    for var in ENV_VARS:
        os.environ[var] = str(n)
    os.environ["ROADSENSE_THREADS"] = str(n)  # torch_utils.setup and child processes read it
    from threadpoolctl import threadpool_limits

    threadpool_limits(n)
    if "numba" in sys.modules:
        sys.modules["numba"].set_num_threads(n)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)


def report() -> str:
    """The thread counts of the pools the stage actually loaded (the stage log's last line)."""
    from threadpoolctl import threadpool_info

    parts = [f"{p['internal_api']} {p['num_threads']}" for p in threadpool_info()]
    if "numba" in sys.modules:
        parts.append(f"numba {sys.modules['numba'].get_num_threads()}")
    if "torch" in sys.modules:
        parts.append(f"torch {sys.modules['torch'].get_num_threads()}")
    return "threads: " + ", ".join(parts)


_CPU_REPORT = re.compile(r"^cpu: ([0-9.]+) s ", re.M)


def cpu_report() -> str:
    """The stage's CPU time (its process and the children it waited for), its log's last line. Snakemake's benchmark
    file samples it, every 0.5 s for the first 15 s and then every 30 s, and loses what ran after the last sample
    (a 42 s one-thread stage read as 14 CPU s), so the schedule's busy share reads this instead."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return f"cpu: {own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime:.2f} s (process and children)"


def logged_cpu(log_text: str) -> float | None:
    """The CPU seconds cpu_report wrote last in a stage log; None when it has none (the stage failed or predates it)."""
    found = _CPU_REPORT.findall(log_text)
    return float(found[-1]) if found else None

"""threads.pin sizes every pool a stage loads (numba, BLAS/OpenMP, torch) to the stage's threads."""

import subprocess
import sys

import pytest

from roadsense import threads
from roadsense.io import InputError

PROBE = """
import sys
from roadsense import threads
threads.pin(int(sys.argv[1]))
import numpy, numba, torch   # loaded after pin, as the stages load them
numpy.ones((64, 64)) @ numpy.ones((64, 64))
print(threads.report())
"""


@pytest.mark.parametrize("n", [1, 2])
def test_pin_sizes_every_pool_loaded_after_it(n):
    out = subprocess.run([sys.executable, "-c", PROBE, str(n)], capture_output=True, text=True, check=True).stdout
    line = out.strip().splitlines()[-1]
    pools = dict(p.rsplit(" ", 1) for p in line.removeprefix("threads: ").split(", "))
    assert {"numba", "torch"} <= set(pools) and any(k in pools for k in ("openblas", "mkl", "blis")), line
    assert set(pools.values()) == {str(n)}, line


def test_count_reads_roadsense_threads_else_the_declared(monkeypatch):
    monkeypatch.delenv("ROADSENSE_THREADS", raising=False)
    assert threads.count(2) == 2
    monkeypatch.setenv("ROADSENSE_THREADS", "1")
    assert threads.count(2) == 1
    monkeypatch.setenv("ROADSENSE_THREADS", "two")
    with pytest.raises(InputError, match="ROADSENSE_THREADS = 'two': expected a positive integer"):
        threads.count(2)


def test_cpu_report_counts_all_of_the_stage_and_its_children():
    """What Snakemake's sampling loses: CPU run after its last sample, and in a child the stage waited for."""
    code = ("import subprocess, sys, time\nfrom roadsense import threads\n"
            "def burn(s):\n    t = time.process_time()\n    while time.process_time() - t < s:\n        pass\n"
            "burn(0.6)\nsubprocess.run([sys.executable, '-c', 'import time\\nt = time.process_time()\\n"
            "while time.process_time() - t < 0.6: pass'], check=True)\nprint(threads.cpu_report())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    cpu = threads.logged_cpu("threads: numba 1\n" + out)
    assert cpu is not None and 1.2 <= cpu < 5, out
    assert threads.logged_cpu("threads: numba 1\n") is None

"""The project-copy helpers the e2e tests and benchmarks rely on."""

import os
import shutil
import subprocess
import sys

from roadsense.testing import copy_kernel_cache, copy_project, run, stage_benchmarks

KERNEL = "import numba\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n"
CALL = "import kern; print(kern.twice(21))"


def test_a_copy_runs_its_own_source(tmp_path):
    # the venv's editable install points at the checkout; a copy must import its own src/
    project = copy_project(tmp_path / "project")
    out = run([sys.executable, "-c", "import roadsense; print(roadsense.__file__)"], project).stdout.strip()
    assert out.startswith(str(project / "src")), out


def test_stage_benchmarks_reads_snakemake_tsvs_written_since(tmp_path):
    bench = tmp_path / "results/benchmarks/ga"
    bench.mkdir(parents=True)
    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    (bench / "asphalt.tsv").write_text(header + "9.20\t0:00:09\t348.06\t0\t0\t0\t0\t0\t0\t9.0\n")
    assert stage_benchmarks(tmp_path) == {"ga/asphalt": (9.2, "348.06")}
    assert stage_benchmarks(tmp_path, since=(bench / "asphalt.tsv").stat().st_mtime + 1) == {}


def _call_kernel(root):
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "NUMBA_DEBUG_CACHE": "1"}
    return subprocess.run([sys.executable, "-c", CALL], env=env, capture_output=True, text=True, check=True).stdout


def test_a_copy_loads_the_kernels_its_source_compiled(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    (a / "src").mkdir(parents=True)
    (a / "src/kern.py").write_text(KERNEL)
    first = _call_kernel(a)
    assert "data saved" in first and first.rstrip().endswith("42"), first
    (b / "src").mkdir(parents=True)
    shutil.copy2(a / "src/kern.py", b / "src/kern.py")   # copy_project keeps mtimes the same way
    assert copy_kernel_cache(a, b) == 2                     # the index and the one signature's data
    second = _call_kernel(b)
    assert "data loaded" in second and "data saved" not in second, second
    (b / "src/kern.py").write_text(KERNEL + "# edited\n")  # another stamp: compiled again, not loaded stale
    assert "data saved" in _call_kernel(b)

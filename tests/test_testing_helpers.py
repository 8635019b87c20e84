"""The project-copy helpers the e2e tests and benchmarks rely on."""

import os
import shutil
import subprocess
import sys

from roadsense.testing import copy_kernel_cache, copy_project, critical_path, run, schedule, stage_benchmarks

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



def test_schedule_takes_each_jobs_times_from_its_benchmark_file_and_its_deps_from_the_registry(tmp_path):
    from roadsense import config

    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    for job, wall, end, cpu in (("road/asphalt", 2.0, 1002.0, 1.5), ("ga/asphalt", 5.0, 1010.0, 4.0),
                                ("damper", 1.0, 1001.0, 0.8), ("road/gravel", 3.0, 1003.0, 2.5)):
        tsv = tmp_path / "results/benchmarks" / f"{job}.tsv"
        tsv.parent.mkdir(parents=True, exist_ok=True)
        tsv.write_text(header + f"{wall}\t0\t100.0\t0\t0\t0\t0\t0\t0\t{cpu}\n")
        os.utime(tsv, (end, end))
    jobs = schedule(tmp_path, config.load(["preset=tiny"]))
    assert set(jobs) == {"road/asphalt", "ga/asphalt", "damper", "road/gravel"}
    assert jobs["ga/asphalt"]["deps"] == {"road/asphalt"} and jobs["damper"]["deps"] == set()
    assert (jobs["ga/asphalt"]["start"], jobs["ga/asphalt"]["end"], jobs["ga/asphalt"]["cpu"]) == (1005.0, 1010.0, 4.0)
    assert critical_path(jobs) == (7.0, ["road/asphalt", "ga/asphalt"])
    # the stage's own CPU figure, its log's last line, over the benchmark file's sampled one
    log = tmp_path / "results/logs/ga/asphalt.log"
    log.parent.mkdir(parents=True)
    log.write_text("GA asphalt: ...\nthreads: numba 1\ncpu: 4.75 s (process and children)\n")
    assert schedule(tmp_path, config.load(["preset=tiny"]))["ga/asphalt"]["cpu"] == 4.75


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

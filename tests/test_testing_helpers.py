"""The project-copy helpers the e2e tests and benchmarks rely on."""

import sys

from roadsense.testing import copy_project, run, stage_benchmarks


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

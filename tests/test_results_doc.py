"""docs/results.md is gathered from a default-preset run's reports, never typed: the header names the run, the
headings move down a level, links point back into reports/, and a tiny-preset run is refused."""

import pytest

from roadsense import paths
from roadsense.io import InputError
from roadsense.report import results_doc


def _reports(root, preset):
    (root / "reports").mkdir()
    (root / paths.REPRODUCTION_MD).write_text(
        f"# Reproduction\n\nPreset `{preset}` · data source `synthetic` · git commit `abc123` · params hash `ff00`.\n\n"
        "## Table 4\n\n| a |\n\nSee [verdict.md](verdict.md) and ![map](figures/verdict_map.png).\n")
    (root / paths.VERDICT_MD).write_text("# Verdict\n\n## The map\n\n![map](figures/verdict_map.png)\n")
    (root / paths.ASSUMPTIONS_MD).write_text("# Assumptions\n\nbody\n")


def test_results_doc_quotes_the_reports_of_a_default_run(tmp_path):
    _reports(tmp_path, "default")
    text = results_doc.render(tmp_path, "a test CPU, 2 cores")
    assert text.startswith("# Results on the default preset\n")
    assert "git commit `abc123`, params hash `ff00`, on a test CPU, 2 cores" in text
    assert "\n## Reproduction\n" in text and "\n### Table 4\n" in text and "\n### The map\n" in text
    assert "](figures/verdict_map.png)" in text and "[verdict.md](#verdict.md)" in text
    assert results_doc.figures(text) == ["figures/verdict_map.png"]
    assert text.index("## Reproduction") < text.index("## Verdict") < text.index("## Assumptions")


def test_results_doc_refuses_other_presets_and_missing_reports(tmp_path):
    with pytest.raises(InputError, match="missing: run `make reproduce` first"):
        results_doc.render(tmp_path, "cpu")
    _reports(tmp_path, "tiny")
    with pytest.raises(InputError, match="not from a default-preset run"):
        results_doc.render(tmp_path, "cpu")


def test_write_copies_every_figure_the_page_shows(tmp_path, monkeypatch):
    _reports(tmp_path, "default")
    monkeypatch.setattr(results_doc, "repo_root", lambda: tmp_path)
    with pytest.raises(InputError, match="reports/figures/verdict_map.png missing"):
        results_doc.write()
    assert not (tmp_path / results_doc.OUT).exists()
    (tmp_path / "reports/figures").mkdir()
    (tmp_path / "reports/figures/verdict_map.png").write_bytes(b"png")
    (tmp_path / "docs").mkdir()
    assert results_doc.write() == 0
    assert (tmp_path / "docs/figures/verdict_map.png").read_bytes() == b"png"
    assert "](figures/verdict_map.png)" in (tmp_path / results_doc.OUT).read_text()


def test_the_machine_is_named_with_its_vector_units():
    """Trainings on CPUs with other vector units give other models: the page names the units, not just the model."""
    info = "processor\t: 0\nmodel name\t: Some CPU\nflags\t\t: fpu sse2 avx2 avx512f avx512_bf16\n"
    assert results_doc.describe(info, 2) == "Some CPU (AVX2, AVX-512, AVX512-BF16), 2 cores"
    assert results_doc.describe(info.replace(" avx512f avx512_bf16", " amx_bf16"), 4) == "Some CPU (AVX2, AMX-BF16), 4 cores"
    assert results_doc.describe("flags\t: sse2\n", 1) == "an unknown CPU (no AVX2), 1 core"

"""The reproduction report's sentence on the predict stage's photos, for each way the photos were read out."""

import json

import pytest

from roadsense import config, paths
from roadsense.report.reproduction import _external

BASE = {"n_images": 8, "n_labelled": 8, "n_skipped": 0, "accuracy": 0.75, "macro_f1": 0.7, "ece": 0.1,
        "recall": {"asphalt": 1.0, "gravel": 0.5}, "before_head": {"accuracy": 0.5}}


@pytest.mark.parametrize("extra, says", [
    ({"head": {"labelled": "few", "block": 2, "cv_accuracy": 0.8, "temperature": 1.5}},
     "read out by a head fitted on `predict.labelled` = `few` (block 2"),
    ({"readout": {"file": "out/readout_adapted.json", "heads": 2, "blocks": [1, 2]}},
     "read out by the read-out file `out/readout_adapted.json` (blocks [1, 2]"),
])
def test_the_report_names_what_read_the_photos_out(tmp_path, monkeypatch, extra, says):
    monkeypatch.chdir(tmp_path)
    (tmp_path / paths.PREDICT_METRICS).parent.mkdir(parents=True)
    (tmp_path / paths.PREDICT_METRICS).write_text(json.dumps({**BASE, **extra}))
    (tmp_path / "photos").mkdir()
    cfg = config.load([f"predict.images={tmp_path / 'photos'}"])
    text = "\n".join(_external(cfg))
    assert says in text and "the CNN's own read-out 0.5000)" in text and "Accuracy **0.7500**" in text

"""classifier.init: the autoencoder and the CNN start from an exported recogniser (sim-to-real fine-tuning)."""

import json

import pytest
import torch

from roadsense import config, dag, paths
from roadsense.io import InputError
from roadsense.vision import pretrained
from roadsense.vision.autoencoder import TiedAutoencoder
from roadsense.vision.models import save_autoencoder, save_classifier
from roadsense.vision.torch_utils import setup
from roadsense.vision.train import build_classifier, train_autoencoder, train_classifier
from tests.conftest import copy_project, run

CLASSES = ["asphalt", "cement", "gravel", "pebble"]


def _trained(tmp_path, monkeypatch, cfg, classes=CLASSES, seed=3):
    """Models saved as a run's (results/...) with weights unlike a fresh start, then exported to tmp_path/init."""
    monkeypatch.chdir(tmp_path)
    torch.manual_seed(seed)
    cnn = build_classifier(cfg.classifier, len(classes), cfg.data.image_size)
    with torch.no_grad():
        for p in cnn.parameters():
            p.add_(torch.randn_like(p))
    save_classifier(cnn, classes, cfg.data.image_size, cfg.classifier.input, cfg.data.auto_contrast)
    size = cfg.data.image_size
    ae = TiedAutoencoder(size * size * 3, cfg.autoencoder.hidden, init_seed=seed + 1)
    save_autoencoder(ae, cfg.data.auto_contrast)
    return cnn, ae, pretrained.export(tmp_path / "init")


def test_export_then_init_starts_both_models_from_those_weights(tmp_path, monkeypatch, shards):
    cfg = config.load(["preset=tiny", "classifier.device=cpu"])
    cnn, ae, written = _trained(tmp_path, monkeypatch, cfg)
    assert [p.name for p in written] == ["autoencoder.pt", "classifier.pt"]
    cfg = config.load(["preset=tiny", "classifier.device=cpu", f"classifier.init={tmp_path / 'init'}",
                       "classifier.lr=1e-30", "classifier.epochs=1", "autoencoder.lr=1e-30", "autoencoder.epochs=1"])
    dev = setup(0, "cpu")
    state = pretrained.init_state(cfg, "classifier", dev)
    model, _ = train_classifier(cfg.classifier, shards["train"], shards["val"], dev, tmp_path / "ck.pt",
                                log=lambda m: None, start=lambda m: pretrained.start_classifier(m, state, CLASSES, cfg))
    for k, v in cnn.state_dict().items():         # lr ~ 0: what training started from is what it ends with
        if not k.endswith(("running_mean", "running_var", "num_batches_tracked")):
            assert torch.allclose(model.state_dict()[k], v, atol=1e-6), k
    ae_state = pretrained.init_state(cfg, "autoencoder", dev)
    messages = []
    model, _ = train_autoencoder(cfg.autoencoder, shards["train"], dev, log=messages.append,
                                 start=lambda m: pretrained.start_autoencoder(m, ae_state, cfg))
    assert "AE init: the weights of classifier.init" in messages and not any("principal" in m for m in messages)
    assert torch.allclose(model.W, ae.W, atol=1e-6)


def test_other_classes_start_the_last_layer_afresh_and_other_shapes_are_refused(tmp_path, monkeypatch):
    cfg = config.load(["preset=tiny"])
    cnn, _, _ = _trained(tmp_path, monkeypatch, cfg, classes=["asphalt", "gravel", "pebble", "cement"])
    init = f"classifier.init={tmp_path / 'init'}"
    cfg = config.load(["preset=tiny", init])
    state = pretrained.init_state(cfg, "classifier", "cpu")
    torch.manual_seed(0)
    fresh = build_classifier(cfg.classifier, 4, 32)
    head = list(fresh.state_dict())[-2:]
    before = {k: v.clone() for k, v in fresh.state_dict().items()}
    logs = []
    pretrained.start_classifier(fresh, state, CLASSES, cfg, log=logs.append)
    assert "the last layer starts afresh" in logs[0]
    for k, v in fresh.state_dict().items():
        assert torch.equal(v, before[k] if k in head else cnn.state_dict()[k]), k
    wide = build_classifier(config.load(["preset=tiny", "classifier.fc_width=8"]).classifier, 4, 32)
    with pytest.raises(InputError, match=f"classifier.init = {tmp_path / 'init'}: its CNN has another shape"):
        pretrained.start_classifier(wide, state, CLASSES, cfg)
    with pytest.raises(InputError, match="its CNN was trained on decoded images, classifier.input = raw"):
        pretrained.start_classifier(fresh, state, CLASSES, config.load(["preset=tiny", init, "classifier.input=raw"]))
    with pytest.raises(InputError, match="its CNN was trained with data.auto_contrast = False, this run has True"):
        pretrained.start_classifier(fresh, state, CLASSES, config.load(["preset=tiny", init, "data.auto_contrast=true"]))
    with pytest.raises(InputError, match="its autoencoder was trained with data.auto_contrast = False, this run has True"):
        pretrained.start_autoencoder(TiedAutoencoder(32 * 32 * 3, 32), pretrained.init_state(cfg, "autoencoder", "cpu"),
                                     config.load(["preset=tiny", init, "data.auto_contrast=true"]))
    ae = TiedAutoencoder(32 * 32 * 3, 16)
    with pytest.raises(InputError, match=r"its autoencoder is 3072 -> 32, this one 3072 -> 16"):
        pretrained.start_autoencoder(ae, pretrained.init_state(cfg, "autoencoder", "cpu"), cfg)
    with pytest.raises(InputError, match="classifier.init = nowhere: no classifier.pt in it"):
        pretrained.init_state(config.load(["preset=tiny", "classifier.init=nowhere"]), "classifier", "cpu")


def test_export_without_a_trained_model_is_one_line(tmp_path):
    proj = copy_project(tmp_path / "p")
    proc = run(["roadsense", "export-recogniser", "--out", "models/synthetic"], proj, check=False)
    assert proc.returncode == 2 and proc.stderr.strip() == (
        f"roadsense export-recogniser: error: {paths.AE_MODEL}: no trained model to export; run the pipeline first "
        "(snakemake -j2 evaluate)")
    assert not (proj / "models").exists()


def test_the_init_files_are_inputs_of_the_autoencoder_and_classifier_stages_only():
    cfg = config.load(["preset=tiny", "classifier.init=models/synthetic"])
    stages = dag.dvc_yaml(cfg)["stages"]
    assert "models/synthetic/autoencoder.pt" in stages["autoencoder"]["deps"]
    assert "models/synthetic/classifier.pt" in stages["classifier"]["deps"]
    assert "classifier.init" in stages["autoencoder"]["params"][0][paths.CONFIG]   # set or unset, the AE reruns
    others = json.dumps({k: v for k, v in stages.items() if k not in ("autoencoder", "classifier")})
    assert "models/synthetic/" not in others
    view = dag.SnakemakeView(cfg, [])
    assert "models/synthetic/classifier.pt" in view.extras("classifier")
    assert "models/synthetic/autoencoder.pt" not in view.extras("classifier")
    assert not any("models/" in d for d in dag.dvc_yaml(config.load(["preset=tiny"]))["stages"]["classifier"]["deps"])

"""Training loops on tiny shards: determinism on CPU, checkpoint resume, decoded stream, scores."""

import numpy as np
import pytest
import torch

from roadsense import config
from roadsense.vision import evaluate
from roadsense.vision.torch_utils import setup
from roadsense.vision.train import decode_stream, train_autoencoder, train_classifier




def tiny_cfg():
    return config.load(["preset=tiny"])


def test_classifier_is_deterministic_on_cpu_and_resumes_from_checkpoint(shards, tmp_path):
    cc = tiny_cfg().classifier
    dev = setup(cc.seed, "cpu")
    _, full = train_classifier(cc, shards["train"], shards["val"], dev, tmp_path / "a.pt", log=lambda m: None)
    setup(cc.seed, "cpu")
    _, again = train_classifier(cc, shards["train"], shards["val"], dev, tmp_path / "b.pt", log=lambda m: None)
    def numbers(history):  # everything but the wall clock
        return [{k: v for k, v in row.items() if k != "elapsed_s"} for row in history]

    assert numbers(full) == numbers(again)  # same params, same data -> the same numbers
    # Ctrl-C right after epoch 1's checkpoint, then the same run started again
    def interrupt(message):
        if message.startswith("epoch 1/"):
            raise KeyboardInterrupt

    setup(cc.seed, "cpu")
    with pytest.raises(KeyboardInterrupt):
        train_classifier(cc, shards["train"], shards["val"], dev, tmp_path / "c.pt", log=interrupt)
    messages = []
    _, resumed = train_classifier(cc, shards["train"], shards["val"], dev, tmp_path / "c.pt", log=messages.append)
    assert any("resuming" in m and "after epoch 1" in m for m in messages)
    assert [r["train_loss"] for r in resumed] == pytest.approx([r["train_loss"] for r in full])
    assert len(resumed) == len(full)
    # training time counts the interrupted run too: the clock carries on from its last checkpoint
    elapsed = [r["elapsed_s"] for r in resumed]
    assert elapsed == sorted(elapsed) and elapsed[0] > 0


def test_autoencoder_learns_and_decoded_stream_keeps_order_and_labels(shards):
    ae = tiny_cfg().autoencoder.model_copy(update={"epochs": 10, "hidden": 64, "batch_size": 8, "lr": 0.01})
    dev = setup(0, "cpu")
    model, hist = train_autoencoder(ae, shards["train"], dev, log=lambda m: None)
    assert hist[-1]["loss"] < 0.8 * hist[0]["loss"] and hist[-1]["psnr_db"] > hist[0]["psnr_db"] + 1.0
    decoded = list(decode_stream(model, shards["val"], 5, dev, ae.precision))
    assert [lab for _, lab in decoded] == shards["val"].labels.tolist()
    assert decoded[0][0].shape == (32, 32, 3) and decoded[0][0].dtype == np.uint8


def test_scores_from_a_known_confusion():
    labels = np.array([0, 0, 1, 1, 2, 2])
    pred = np.array([0, 1, 1, 1, 2, 0])
    cm = evaluate.confusion(labels, pred, 3)
    assert cm.tolist() == [[1, 1, 0], [0, 2, 0], [1, 0, 1]]
    s = evaluate.per_class_scores(cm, ["a", "b", "c"])
    assert s["precision"].tolist() == pytest.approx([0.5, 2 / 3, 1.0])
    assert s["recall"].tolist() == pytest.approx([0.5, 1.0, 0.5])


@pytest.mark.slow
def test_paper_preset_full_size_smoke():
    """A couple of iterations at the paper's sizes on the CPU: 228 px, VGG16-BN full width, AE hidden 512."""
    from roadsense.vision.autoencoder import TiedAutoencoder, ae_loss
    from roadsense.vision.train import build_classifier

    cfg = config.load(["preset=paper"])
    torch.manual_seed(0)
    x = torch.rand(2, 3, 228, 228)
    ae = TiedAutoencoder(228 * 228 * 3, cfg.autoencoder.hidden)
    opt = torch.optim.Adam(ae.parameters())
    for _ in range(2):
        loss = ae_loss(ae, x, ae(x), cfg.autoencoder.weight_decay)
        opt.zero_grad()
        loss.backward()
        opt.step()
    net = build_classifier(cfg.classifier, 4, 228)
    opt = torch.optim.Adam(net.parameters())
    y = torch.tensor([0, 3])
    for _ in range(2):
        loss = torch.nn.functional.cross_entropy(net(ae(x).detach()), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert torch.isfinite(loss)

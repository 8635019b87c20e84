"""Precision (auto | fp32 | bf16): what auto resolves to, that bf16 autocast really runs, keeps fp32 weights and
optimiser state, and is identical run to run on the CPU at a fixed thread count."""

import numpy as np
import pytest
import torch

from roadsense import config
from roadsense.vision.models import Recogniser, save_autoencoder, save_classifier
from roadsense.vision.torch_utils import autocast, cpu_has_bf16, setup, uses_bf16
from roadsense.vision.train import decode_stream, predict, train_autoencoder, train_classifier

CPU, CUDA = torch.device("cpu"), torch.device("cuda")


@pytest.mark.parametrize("flags, expect", [
    ("fpu sse avx512f avx512_bf16 amx_tile", True),
    ("fpu sse avx512f amx_bf16 amx_tile amx_int8", True),
    ("fpu sse avx2 avx512f avx512_vnni", False),
    ("fpu sse amx_bf16x", False),             # whole flags only
])
def test_cpu_bf16_from_cpuinfo_flags(flags, expect):
    cpuinfo = f"processor\t: 0\nmodel name\t: Some CPU\nflags\t\t: {flags}\n\nprocessor\t: 1\nflags\t\t: {flags}\n"
    assert cpu_has_bf16(cpuinfo) is expect
    assert cpu_has_bf16("") is False


def test_precision_resolution():
    assert uses_bf16("auto", CUDA) and uses_bf16("bf16", CPU) and uses_bf16("bf16", CUDA)
    assert not uses_bf16("fp32", CPU) and not uses_bf16("fp32", CUDA)
    assert uses_bf16("auto", CPU) is cpu_has_bf16()
    c = config.load(["preset=tiny", "classifier.precision=auto"])
    assert c.classifier.precision == "auto" and c.autoencoder.precision == "fp32"   # the defaults: params.yaml


def test_fp32_autocast_is_the_plain_path_and_bf16_is_not():
    torch.manual_seed(0)
    a, b = torch.rand(8, 32), torch.rand(32, 16)
    with autocast(CPU, "fp32"):
        plain = a @ b
    with autocast(CPU, "bf16"):
        half = a @ b
    assert plain.dtype == torch.float32 and torch.equal(plain, a @ b)
    assert half.dtype == torch.bfloat16




class _OneBatch:
    """What train.predict reads of a dataset: here one in-memory batch."""

    def __init__(self, images, labels):
        self.batch = (images, labels)

    def batches(self, batch_size, shuffle=False):
        yield self.batch


def _cnn(cc, shards, path, seed):
    setup(seed, "cpu")
    return train_classifier(cc, shards["train"], shards["val"], CPU, path, log=lambda m: None)


def test_bf16_training_is_bitwise_identical_run_to_run_with_fp32_weights(shards, tmp_path, monkeypatch):
    monkeypatch.setenv("ROADSENSE_THREADS", "2")   # setup() pins it: the fixed thread count
    cfg = config.load(["preset=tiny"])
    cc = cfg.classifier.model_copy(update={"precision": "bf16"})
    (m1, h1), (m2, h2) = _cnn(cc, shards, tmp_path / "a.pt", cc.seed), _cnn(cc, shards, tmp_path / "b.pt", cc.seed)
    s1, s2 = m1.state_dict(), m2.state_dict()
    assert all(torch.equal(s1[k], s2[k]) for k in s1)
    assert [r["train_loss"] for r in h1] == [r["train_loss"] for r in h2]
    assert all(t.dtype == torch.float32 for t in m1.parameters())           # master weights stay fp32
    opt_state = torch.load(tmp_path / "a.pt", weights_only=False)["optimizer"]["state"]
    assert opt_state and all(v.dtype == torch.float32 for s in opt_state.values() for k, v in s.items() if k != "step")
    m32, _ = _cnn(cfg.classifier.model_copy(update={"precision": "fp32"}), shards, tmp_path / "c.pt", cc.seed)
    assert not all(torch.equal(s1[k], m32.state_dict()[k]) for k in s1)    # bf16 really ran
    p1 = predict(m1, shards["val"], 4, CPU, "bf16")[0]
    assert (p1 == predict(m2, shards["val"], 4, CPU, "bf16")[0]).all()

    ae = cfg.autoencoder.model_copy(update={"precision": "bf16", "init": "glorot", "epochs": 2})
    runs = []
    for _ in range(2):
        setup(ae.seed, "cpu")
        model, hist = train_autoencoder(ae, shards["train"], CPU, log=lambda m: None)
        runs.append((model, hist, list(decode_stream(model, shards["val"], 5, CPU, "bf16"))))
    (a, ha, da), (b, hb, db) = runs
    assert torch.equal(a.W, b.W) and torch.equal(a.q, b.q) and ha == hb and a.W.dtype == torch.float32
    assert all((x == y).all() for (x, _), (y, _) in zip(da, db))

    # the recogniser (control, predict) runs the decode stage's and evaluate's bf16 path, batch for batch
    monkeypatch.chdir(tmp_path)
    save_autoencoder(a, False)
    save_classifier(m1, shards["train"].classes, 32, "decoded", False)   # the decode stage's input as it is
    over = ["preset=tiny", "data.auto_contrast=false", "classifier.precision=bf16", "autoencoder.precision=bf16", "classifier.device=cpu"]
    recognise = Recogniser(config.load(over), 0)
    images = np.stack([shards["val"][i][0] for i in range(len(shards["val"]))])
    decoded = list(decode_stream(a, shards["val"], 64, CPU, "bf16"))
    expect = predict(m1, _OneBatch(np.stack([d for d, _ in decoded]), np.array([lab for _, lab in decoded])), 64,
                     CPU, "bf16")[0]
    assert np.array_equal(recognise(images), expect)

"""Model tests: VGG16-BN against Table 1, tied autoencoder against section 3.1 (CPU, fast)."""

import math

import numpy as np

import pytest
import torch

from roadsense import config
from roadsense.vision.autoencoder import TiedAutoencoder, ae_loss, psnr
from roadsense.vision.vgg import VGG16BN, count_parameters, layer_table

# Table 1, in order: (kernel depth, out channels) for the 13 convs.
TABLE1_CONVS = [(3, 64), (64, 64), (64, 128), (128, 128), (128, 256), (256, 256), (256, 256),
                (256, 512), (512, 512), (512, 512), (512, 512), (512, 512), (512, 512)]


def _table1_param_count(n_classes: int, side: int = 7) -> dict:
    """Independent hand count from Table 1 (conv w+b, BN gamma+beta, FC w+b)."""
    conv = sum(9 * cin * cout + cout for cin, cout in TABLE1_CONVS)
    bn = sum(2 * cout for _, cout in TABLE1_CONVS)
    fc_dims = [512 * side * side, 4096, 4096, n_classes]
    fc = sum(a * b + b for a, b in zip(fc_dims, fc_dims[1:]))
    return {"total": conv + bn + fc, "conv": conv, "fc": fc, "bn": bn}


@pytest.fixture(scope="module")
def vgg_full():
    torch.manual_seed(0)
    return VGG16BN(n_classes=4, input_size=228)


# ---------------------------------------------------------------- VGG16-BN


def test_vgg_layers_match_table1(vgg_full):
    rows = layer_table(vgg_full, 228)
    convs = [r for r in rows if r["type"] == "conv"]
    pools = [r for r in rows if r["type"] == "pool"]
    fcs = [r for r in rows if r["type"] == "fc"]
    assert [(r["kernel"], r["out"]) for r in convs] == [((3, 3, cin), cout) for cin, cout in TABLE1_CONVS]
    assert len(pools) == 5 and all(r["kernel"] == (2, 2) for r in pools)
    assert [r["shape"][1] for r in pools] == [114, 57, 28, 14, 7]
    assert [r["out"] for r in fcs] == [4096, 4096, 4]
    assert vgg_full.classifier[0].in_features == 512 * 7 * 7
    # every conv is followed by BN then ReLU
    feats = list(vgg_full.features)
    for i, m in enumerate(feats):
        if isinstance(m, torch.nn.Conv2d):
            assert isinstance(feats[i + 1], torch.nn.BatchNorm2d) and isinstance(feats[i + 2], torch.nn.ReLU)
            assert m.padding == (1, 1) and m.stride == (1, 1)


def test_vgg_parameter_count(vgg_full):
    counts = count_parameters(vgg_full)
    expected = _table1_param_count(4)
    print(f"\nVGG16BN(4 classes, 228 px) parameters: {counts}")
    assert abs(counts["total"] - expected["total"]) < 100_000
    assert counts == expected  # exact split too
    assert abs(counts["total"] / 1e6 - 134.3) < 0.1
    assert abs(counts["conv"] / 1e6 - 14.7) < 0.1
    assert counts["total"] == counts["conv"] + counts["fc"] + counts["bn"]


def test_vgg_forward_shape_and_proba(vgg_full):
    vgg_full.eval()
    x = torch.rand(2, 3, 228, 228)
    with torch.no_grad():
        logits = vgg_full(x)
    assert logits.shape == (2, 4)
    proba = vgg_full.predict_proba(x)
    assert proba.shape == (2, 4)
    assert torch.allclose(proba.sum(1), torch.ones(2), atol=1e-5)
    assert torch.allclose(proba, torch.softmax(logits, 1), atol=1e-6)


@pytest.mark.parametrize("width,input_size,side", [(0.125, 64, 2), (0.25, 32, 1), (0.01, 100, 3)])
def test_vgg_small_keeps_topology(width, input_size, side):
    m = VGG16BN(n_classes=3, input_size=input_size, width=width, fc_width=32, dropout=0.1)
    rows = layer_table(m)
    convs = [r for r in rows if r["type"] == "conv"]
    assert len(convs) == 13
    assert sum(r["type"] == "pool" for r in rows) == 5
    assert [r["out"] for r in rows if r["type"] == "fc"] == [32, 32, 3]
    assert [r["out"] for r in convs] == [max(1, round(c * width)) for _, c in TABLE1_CONVS]
    assert rows[-4]["shape"][1:] == (side, side)  # after pool5
    assert m(torch.rand(2, 3, input_size, input_size)).shape == (2, 3)


def test_vgg_width_scaling_and_default_fc():
    m = VGG16BN(n_classes=4, input_size=64, width=0.125)
    assert [r["out"] for r in layer_table(m) if r["type"] == "conv"] == [8, 8, 16, 16] + [32] * 3 + [64] * 6
    assert [r["out"] for r in layer_table(m) if r["type"] == "fc"] == [512, 512, 4]


def test_vgg_rejects_too_small_input():
    with pytest.raises(ValueError):
        VGG16BN(n_classes=4, input_size=16, width=0.1)


# ---------------------------------------------------------------- tied autoencoder


def test_ae_weights_are_tied():
    ae = TiedAutoencoder(n_input=12, n_hidden=5, init_seed=0)
    params = dict(ae.named_parameters())
    assert set(params) == {"W", "p", "q"}
    assert [n for n, t in params.items() if t.dim() == 2] == ["W"]  # the only weight matrix
    assert ae.W.shape == (5, 12)
    with torch.no_grad():
        ae.q.normal_()
        ae.p.normal_()
    x = torch.rand(3, 12)
    h = torch.rand(3, 5)
    assert torch.allclose(ae.encode(x), torch.sigmoid(x @ ae.W.T + ae.p))
    assert torch.allclose(ae.decode(h), torch.sigmoid(h @ ae.W + ae.q))


def test_ae_gradient_step_moves_encoder_and_decoder_together():
    torch.manual_seed(0)
    ae = TiedAutoencoder(n_input=12, n_hidden=5, init_seed=0)
    x, h = torch.rand(4, 12), torch.rand(4, 5)
    enc0, dec0 = ae.encode(x).detach(), ae.decode(h).detach()
    p0 = ae.p.detach().clone()
    # Loss through the decoder only: with tied weights the encoder must change as well.
    opt = torch.optim.SGD([ae.W, ae.q], lr=1.0)
    ae.decode(h).sum().backward()
    opt.step()
    assert torch.equal(ae.p, p0)
    assert not torch.allclose(ae.decode(h), dec0)
    assert not torch.allclose(ae.encode(x), enc0)


def test_ae_shapes_and_seed():
    a, b = TiedAutoencoder(3 * 4 * 4, 6, init_seed=1), TiedAutoencoder(3 * 4 * 4, 6, init_seed=1)
    assert torch.equal(a.W, b.W)
    bound = math.sqrt(6 / (48 + 6))
    assert a.W.abs().max() <= bound
    x = torch.rand(2, 3, 4, 4)
    assert a(x).shape == x.shape
    assert a(x.flatten(1)).shape == (2, 48)
    assert a.encode(x).shape == (2, 6)


def test_ae_loss_matches_hand_computation():
    ae = TiedAutoencoder(n_input=2, n_hidden=1)
    with torch.no_grad():
        ae.W.copy_(torch.tensor([[1.0, 2.0]]))  # ||W||_F^2 = 5
    x = torch.tensor([[0.0, 1.0], [1.0, 1.0]])
    r = torch.tensor([[0.5, 0.5], [1.0, 0.0]])
    # sample 1: 0.25 + 0.25 = 0.5 ; sample 2: 0 + 1 = 1 ; mean of halves = (0.25 + 0.5)/2 = 0.375
    # + lambda/2 * 5 with lambda = 0.1 -> 0.25 ; J = 0.625
    assert ae_loss(ae, x, r, weight_decay=0.1).item() == pytest.approx(0.625)
    assert ae_loss(ae, x, r, weight_decay=0.0).item() == pytest.approx(0.375)
    # image-shaped inputs give the same value as flattened ones
    assert ae_loss(ae, x.reshape(2, 1, 1, 2), r.reshape(2, 1, 1, 2), 0.1).item() == pytest.approx(0.625)


def test_psnr():
    x = torch.rand(2, 3, 8, 8)
    assert psnr(x, x.clone()) == math.inf
    assert psnr(x, x + 0.1) == pytest.approx(20.0, abs=1e-4)  # mse 0.01 -> 20 dB
    assert psnr(torch.zeros(4), torch.ones(4)) == pytest.approx(0.0)


def test_ae_training_lowers_loss():
    torch.manual_seed(0)
    x = torch.rand(16, 3, 8, 8)
    ae = TiedAutoencoder(n_input=3 * 8 * 8, n_hidden=32, init_seed=0)
    opt = torch.optim.Adam(ae.parameters(), lr=1e-2)
    with torch.no_grad():
        loss0 = ae_loss(ae, x, ae(x), 1e-4).item()
        psnr0 = psnr(x, ae(x))
    for _ in range(50):
        opt.zero_grad()
        loss = ae_loss(ae, x, ae(x), 1e-4)
        loss.backward()
        opt.step()
    with torch.no_grad():
        loss1 = ae_loss(ae, x, ae(x), 1e-4).item()
        psnr1 = psnr(x, ae(x))
    assert loss1 < 0.8 * loss0
    assert psnr1 > psnr0


def test_pca_staircase_init_codes_principal_directions_where_glorot_does_not():
    """Low-rank 'images': the staircase start reconstructs them to a few % of the mean image's error;
    a Glorot start is worse than the mean image. The sample is not modified."""
    rng = np.random.default_rng(0)
    basis = np.linalg.qr(rng.normal(size=(300, 5)))[0].T
    coef = rng.normal(size=(600, 5)) * np.array([1.0, 0.8, 0.6, 0.4, 0.2])
    x = torch.tensor(np.clip(0.5 + coef @ basis, 0, 1), dtype=torch.float32)
    before = x.clone()
    mean_mse = (x - x.mean(0)).pow(2).mean().item()
    for hidden in (16, 64):
        ae, glorot = TiedAutoencoder(300, hidden, init_seed=0), TiedAutoencoder(300, hidden, init_seed=0)
        coded = ae.init_pca_staircase(x)
        assert coded >= 5
        with torch.no_grad():
            assert (ae(x) - x).pow(2).mean().item() < 0.1 * mean_mse
            assert (glorot(x) - x).pow(2).mean().item() > mean_mse
        torch.testing.assert_close(x, before)
    # deterministic
    a, b = TiedAutoencoder(300, 16), TiedAutoencoder(300, 16)
    a.init_pca_staircase(x), b.init_pca_staircase(x)
    torch.testing.assert_close(a.W, b.W)


def test_saved_model_bytes_depend_on_the_weights_only(tmp_path):
    """The same weights saved to two places give the same bytes (torch.save names its zip folder after the
    file it writes; through a random temp name every run's model.pt differed, and DVC saw a change)."""
    from roadsense.vision.torch_utils import save

    torch.manual_seed(0)
    state = {"state": TiedAutoencoder(48, 8).state_dict(), "hidden": 8}
    save(state, tmp_path / "a" / "model.pt")
    save(state, tmp_path / "b" / "other.pt")
    assert (tmp_path / "a/model.pt").read_bytes() == (tmp_path / "b/other.pt").read_bytes()
    loaded = torch.load(tmp_path / "b/other.pt", weights_only=True)
    assert torch.equal(loaded["state"]["W"], state["state"]["W"]) and not list(tmp_path.rglob(".*tmp*"))


def test_setup_turns_deterministic_algorithms_on_without_loading_inductor():
    """torch.use_deterministic_algorithms imports torch._inductor.config (0.86 s of a stage that only runs
    models: decode, evaluate, control); setup sets the same flag without it, in a fresh process."""
    import subprocess
    import sys

    code = ("import sys, torch\nfrom roadsense.vision.torch_utils import setup\nsetup(0, 'cpu')\n"
            "assert torch.are_deterministic_algorithms_enabled()\n"
            "assert not torch.is_deterministic_algorithms_warn_only_enabled()\n"
            "assert 'torch._inductor' not in sys.modules, 'inductor loaded'\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_setup_keeps_freed_memory_for_the_next_step():
    """A step's multi-megabyte tensors come from the heap, which keeps them when freed for the next step, instead
    of fresh mmap pages the kernel faults in and takes back: glibc's own accounting (mallinfo2) of a 24 MiB block
    malloc'd and freed in a fresh process, with glibc's defaults and after setup."""
    import subprocess
    import sys

    code = ("import ctypes, sys\nfrom roadsense.vision.torch_utils import setup\n"
            "if sys.argv[1] == 'setup':\n    setup(0, 'cpu')\n"
            "class Info(ctypes.Structure):\n"
            "    _fields_ = [(n, ctypes.c_size_t) for n in ('arena', 'ordblks', 'smblks', 'hblks', 'hblkhd',"
            " 'usmblks', 'fsmblks', 'uordblks', 'fordblks', 'keepcost')]\n"
            "libc = ctypes.CDLL('libc.so.6')\nlibc.mallinfo2.restype = Info\n"
            "libc.malloc.restype = ctypes.c_void_p\nlibc.free.argtypes = [ctypes.c_void_p]\n"
            "def info():\n    m = libc.mallinfo2()\n    return m.hblkhd, m.arena\n"
            "h0, a0 = info()\np = libc.malloc(24 << 20)\nh1, a1 = info()\nlibc.free(p)\nh2, a2 = info()\n"
            "print(h1 - h0, h2 - h0, a2 - a1)\n")
    mib = {}
    for mode in ("defaults", "setup"):
        proc = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        mib[mode] = [int(v) >> 20 for v in proc.stdout.split()]
    # (mmapped while held, mmapped after the free, heap change at the free), MiB
    assert mib["defaults"][0] >= 24 and mib["defaults"][1] == 0, mib
    assert mib["setup"] == [0, 0, 0], mib   # served from the heap, which keeps all of it after the free


def test_the_training_step_descends_J_with_its_weight_decay_in_the_optimiser():
    """train.autoencoder_step (J's decay applied by fused Adam) takes the steps plain Adam takes on J itself, and
    reports J before each step."""
    from roadsense.vision.train import autoencoder_optimiser, autoencoder_step

    cfg = config.load(["preset=tiny"]).autoencoder.model_copy(update={"weight_decay": 0.05, "lr": 1e-2})
    x = torch.rand(8, 3, 8, 8)
    ours, ref = (TiedAutoencoder(n_input=3 * 8 * 8, n_hidden=16, init_seed=0) for _ in range(2))
    opt, ref_opt = autoencoder_optimiser(ours, cfg), torch.optim.Adam(ref.parameters(), lr=cfg.lr)
    for _ in range(5):
        loss = ae_loss(ref, x, ref(x), cfg.weight_decay)
        ref_opt.zero_grad()
        loss.backward()
        ref_opt.step()
        reported, _ = autoencoder_step(ours, opt, x, cfg)
        assert reported == pytest.approx(loss.item(), rel=1e-5)
    for a, b in zip(ours.parameters(), ref.parameters()):
        assert torch.allclose(a, b, atol=1e-5)

"""The narrow channels_last BatchNorm pass against torch's own, in float64 and float32."""

import pytest
import torch
from torch import nn

from roadsense.vision import batchnorm
from roadsense.vision.batchnorm import BatchNorm2d


def _pass(bn, x, g):
    x = x.clone().requires_grad_()
    y = bn(x)
    y.backward(g)
    return y.detach(), x.grad, bn.weight.grad, bn.bias.grad, bn.running_mean.clone(), bn.running_var.clone()


def _pair(c, dtype=torch.float32):
    ref = nn.BatchNorm2d(c).to(dtype)
    with torch.no_grad():
        ref.weight.uniform_(0.5, 2.0)
        ref.bias.uniform_(-1.0, 1.0)
    own = BatchNorm2d(c).to(dtype)
    own.load_state_dict(ref.state_dict())
    return ref, own


@pytest.mark.parametrize("c,side,shift", [(8, 16, 0.0), (4, 12, 3.0), (3, 9, 0.0), (12, 8, 40.0), (24, 6, 1.0)])
def test_own_pass_matches_torch_in_float64(c, side, shift):
    """Output, input/weight/bias gradients and both running statistics, two steps (momentum applied twice);
    odd shapes whose element count is not a multiple of 64 lanes, and a channel mean far above its spread."""
    gen = torch.Generator().manual_seed(c)
    ref, own = _pair(c, torch.float64)
    assert own._own_pass(torch.zeros(5, c, side, side, dtype=torch.float32).to(memory_format=torch.channels_last))
    for _ in range(2):
        x = (torch.randn(5, c, side, side, generator=gen, dtype=torch.float64) * 0.5 + shift)
        x = x.to(memory_format=torch.channels_last)
        g = torch.randn(x.shape, generator=gen, dtype=torch.float64).to(memory_format=torch.channels_last)
        ref.zero_grad(), own.zero_grad()
        want, got = _pass(ref, x, g), _pass(_float64_own(own), x, g)
        for w, o in zip(want, got):
            torch.testing.assert_close(o, w, rtol=1e-9, atol=1e-9)
    assert int(own.num_batches_tracked) == int(ref.num_batches_tracked) == 2


def _float64_own(bn):
    """The own pass is float32-only (that is where torch's kernel is slow); float64 exercises the same code."""
    bn._own_pass = lambda x: True
    return bn


def test_float32_is_at_least_as_accurate_as_torch():
    """Against a float64 reference, the own pass's float32 error is no larger than torch's float32 error,
    on a channel mean far above its spread (where a one-pass variance would cancel)."""
    gen = torch.Generator().manual_seed(0)
    x = (torch.randn(16, 8, 32, 32, generator=gen, dtype=torch.float64) * 0.2 + 25.0)
    x = x.to(memory_format=torch.channels_last)
    g = torch.randn(x.shape, generator=gen, dtype=torch.float64).to(memory_format=torch.channels_last)
    ref32, own32 = _pair(8)
    ref64 = nn.BatchNorm2d(8).double()
    ref64.load_state_dict(ref32.state_dict())
    assert own32._own_pass(x.float())
    exact = _pass(ref64, x, g)
    torch32, own = _pass(ref32, x.float(), g.float()), _pass(own32, x.float(), g.float())
    for name, e, t, o in zip(("y", "dx", "dweight", "dbias", "running mean", "running var"), exact, torch32, own):
        assert (o.double() - e).abs().max() <= max(float((t.double() - e).abs().max()), 1e-6), name


def test_momentum_none_is_the_mean_of_the_batches_statistics():
    """AdaBN's use (adapt.adabn): momentum None averages the batches' statistics, as torch does."""
    ref, own = _pair(6)
    for m in (ref, own):
        m.reset_running_stats()
        m.momentum = None
    gen = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for _ in range(3):
            x = torch.randn(4, 6, 10, 10, generator=gen).to(memory_format=torch.channels_last) * 2 + 1
            ref(x), own(x)
    torch.testing.assert_close(own.running_mean, ref.running_mean, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(own.running_var, ref.running_var, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("case", ["eval", "nchw", "16 channels", "32 channels", "bf16", "one value"])
def test_everything_else_is_torchs_own_kernel(case):
    c = int(case.split()[0]) if case.endswith("channels") else 8
    bn = BatchNorm2d(c)
    x = torch.randn(2, c, 4, 4).to(memory_format=torch.channels_last)
    if case == "eval":
        bn.eval()
    elif case == "nchw":
        x = x.contiguous()
    elif case == "bf16":
        x = x.to(torch.bfloat16)
    elif case == "one value":
        x = torch.randn(1, c, 1, 1)
    assert not bn._own_pass(x)


def test_the_network_uses_it_and_keeps_torchs_state_dict():
    from roadsense.vision.vgg import VGG16BN
    net = VGG16BN(4, input_size=32, width=0.0625, fc_width=8)
    bns = [m for m in net.modules() if isinstance(m, nn.BatchNorm2d)]
    assert bns and all(type(m) is BatchNorm2d for m in bns)
    plain = {k: v.shape for k, v in nn.BatchNorm2d(4).state_dict().items()}
    assert {k: v.shape for k, v in bns[0].state_dict().items()} == plain

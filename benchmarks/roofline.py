"""Each vision step against this CPU's measured matmul peak.

FLOPs per step are counted by torch's FlopCounterMode from the shapes of every matmul and convolution it runs
(forward and backward; the optimiser's element-wise work is not counted); the step's median wall gives the
achieved FLOP/s, and its share of the peak is against a large square matmul of the same dtype timed in the same
run (fp32; bf16 only where the CPU has bf16 matrix units, AMX-BF16 or AVX512-BF16, read from its flags: elsewhere
bf16 is emulated and its "peak" would say nothing). The steps are benchmarks/paper_speed.py's, the vision code's
own loop bodies; `+cl` puts the CNN's weights in channels_last as well (its activations already are).

    python benchmarks/roofline.py                                   # default preset
    python benchmarks/roofline.py --presets default,paper --cnn-batch 16 --iterations 1
    python benchmarks/roofline.py autoencoder.batch_size=128 classifier.batch_size=128   # params overrides
    python benchmarks/roofline.py --profile 5      # and where the CNN train step's time goes, Adam plain vs fused
    python benchmarks/roofline.py --paired 15      # and the training steps' shares of the peak, paired per round

On a machine shared with other tenants the peak and a step's wall move by tens of percent within minutes, so one
share read from one peak and one step time can land on either side of a target. `--paired N` times each training
step N times, each between two fresh peaks, and takes the higher peak of the two (the machine at its freest around
that step: a conservative share); it prints the mean share over the N rounds with its 95 % t-interval and says
whether the interval lies above or below --target, or straddles it.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from paper_speed import steps, timed
from roadsense import config
from roadsense.suspension.intervals import interval

DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16}
BF16_FLAGS = ("amx_bf16", "avx512_bf16")


def cpu_flags() -> set[str]:
    try:
        return {f for line in open("/proc/cpuinfo") if line.startswith("flags") for f in line.split(":", 1)[1].split()}
    except OSError:
        return set()


def matmul_peak(dtype: torch.dtype, n: int, repeats: int) -> float:
    """FLOP/s of the fastest of `repeats` n x n x n matmuls (2 n^3 FLOPs each), after one untimed."""
    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    torch.mm(a, b)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best


def step_flops(step) -> int:
    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops()


def paired_shares(cfg, precision: str, rounds: int, matmul_n: int, names=("autoencoder train", "CNN train")):
    """Per training step, `rounds` shares of the peak: the step's FLOP/s over the higher of the peaks timed just
    before and just after it (one step call, after one untimed)."""
    all_steps = steps(cfg, precision, torch.device("cpu"))
    flops = {name: step_flops(all_steps[name][1]) for name in names}
    shares = {name: [] for name in names}
    for _ in range(rounds):
        for name in names:
            step = all_steps[name][1]
            before = matmul_peak(DTYPES[precision], matmul_n, 2)
            wall, _ = timed(step, 1, 1, lambda: None)
            after = matmul_peak(DTYPES[precision], matmul_n, 2)
            shares[name].append(flops[name] / wall / max(before, after))
    return shares


def paired_verdict(shares: list[float], target: float, confidence: float = 0.95) -> str:
    m, lo, hi = interval(shares, confidence)
    where = "above" if lo >= target else "below" if hi < target else "not shown above or below"
    return f"{m:.1%} [{lo:.1%}, {hi:.1%}] of the peak over {len(shares)} rounds: {where} the {target:.0%} target"


def profile_cnn(cfg, n_steps: int, top: int = 8) -> None:
    """Where the CNN train step's time goes (torch.profiler, self CPU time per operator over `n_steps` steps), and
    the optimiser's step alone, torch's default Adam against its fused kernel, on the CNN's own gradients."""
    from torch.profiler import ProfilerActivity, profile

    _, step = steps(cfg, "fp32", torch.device("cpu"))["CNN train"]
    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n_steps):
            step()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events)
    print(f"\nCNN train step, self CPU time per operator over {n_steps} steps ({total / n_steps / 1e3:.1f} ms a step):")
    for e in events[:top]:
        print(f"  {e.key:44} {e.self_cpu_time_total / total:6.1%}")
    net = step.net   # its gradients from the profiled steps are what the optimiser steps on
    weights = sum(p.numel() for p in net.parameters())
    for fused in (False, True):
        opt = torch.optim.Adam(net.parameters(), lr=cfg.classifier.lr, fused=fused)
        wall, _ = timed(opt.step, max(n_steps, 3), 1, lambda: None)
        print(f"  Adam step alone, {'fused' if fused else 'default'}: {wall * 1e3:.2f} ms ({weights / 1e6:.2f} M weights)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="default", help="comma-separated conf/preset names")
    ap.add_argument("--precision", default="", help="comma-separated fp32, bf16 (default: fp32, and bf16 where "
                    "the CPU has bf16 matrix units)")
    ap.add_argument("--iterations", type=int, default=3, help="timed iterations per step (median)")
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    ap.add_argument("--matmul-n", type=int, default=2048, help="side of the peak's square matmul")
    ap.add_argument("--cnn-batch", type=int, default=0, help="CNN batch (0 = the preset's)")
    ap.add_argument("--profile", type=int, default=0, help="profile this many CNN train steps (first preset)")
    ap.add_argument("--paired", type=int, default=0, help="rounds of each training step between two peaks "
                                                         "(first preset, fp32)")
    ap.add_argument("--target", type=float, default=0.4, help="--paired: the share of the peak to judge against")
    ap.add_argument("overrides", nargs="*", help="params overrides (key=value), e.g. autoencoder.batch_size=128")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    flags = cpu_flags()
    bf16_units = sorted(f for f in BF16_FLAGS if f in flags)
    precisions = args.precision.split(",") if args.precision else ["fp32"] + (["bf16"] if bf16_units else [])
    print(f"CPU {args.threads} threads; bf16 matrix units: {', '.join(bf16_units) or 'none'}; torch {torch.__version__}")
    peaks = {p: matmul_peak(DTYPES[p], args.matmul_n, 5) for p in precisions}
    for p, peak in peaks.items():
        print(f"peak {p}: {peak / 1e9:.1f} GFLOP/s ({args.matmul_n}^3 matmul, best of 5)")
    device, sync = torch.device("cpu"), (lambda: None)
    rows = []
    for preset in args.presets.split(","):
        cfg = config.load([f"preset={preset}", *args.overrides])
        for p in precisions:
            for variant in (p, f"{p}+cl"):
                for name, (batch, step) in steps(cfg, variant, device, args.cnn_batch).items():
                    if variant.endswith("+cl") and not name.startswith("CNN"):
                        continue   # the layout is the CNN's weights'; the autoencoder has none
                    flops = step_flops(step)
                    wall, _ = timed(step, args.iterations, args.warmup, sync)
                    rows.append((preset, name, variant, batch, flops, wall, flops / wall / peaks[p]))
                    print(f"{preset:8} {name:18} {variant:8} batch {batch:4}  {flops / 1e9:9.2f} GFLOP  "
                          f"{wall * 1e3:9.1f} ms  {flops / wall / 1e9:7.1f} GFLOP/s  {rows[-1][-1]:6.1%} of peak",
                          flush=True)
    print("\n| preset | step | precision | batch | GFLOP / step | ms / step | GFLOP/s | share of the matmul peak |")
    print("|---|---|---|---|---|---|---|---|")
    for preset, name, variant, batch, flops, wall, share in rows:
        print(f"| {preset} | {name} | {variant} | {batch} | {flops / 1e9:.2f} | {wall * 1e3:.1f} | "
              f"{flops / wall / 1e9:.1f} | {share:.1%} |")
    first = config.load([f"preset={args.presets.split(',')[0]}", *args.overrides]) if args.paired or args.profile else None
    if args.paired:
        print(f"\nPaired: each training step between two fp32 peaks, {args.paired} rounds")
        for name, shares in paired_shares(first, "fp32", args.paired, args.matmul_n).items():
            print(f"  {name:18} {paired_verdict(shares, args.target)}")
    if args.profile:
        profile_cnn(first, args.profile)


if __name__ == "__main__":
    main()

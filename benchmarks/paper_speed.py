"""Paper-preset speed of the vision stages' inner steps, per precision, and the projected wall time.

Times N iterations (after `--warmup` untimed ones) of each torch step at conf/preset/paper.yaml's sizes
(228 px, full-width VGG16-BN, FC 4096, AE hidden 512, the preset's batch sizes), on the vision code's own
functions: autoencoder training step, decode (AE in, uint8 out, batch 256 as the decode stage), CNN training
step, CNN evaluation (inference at the classifier batch). Random uint8 images: the speed does not depend on
their content. Prints images/s per step and precision, then each stage's projected time from the preset's
image counts (epochs x training set, the classifier's validation passes every val_every iterations, the
ablation's second CNN) and their sum: the torch stages of the whole DAG. The non-torch stages (images,
augment, GA, control, reports) are not in it (benchmarks/paper_memory.py times images and augment).

    python benchmarks/paper_speed.py --iterations 2                   # CPU, fp32 and bf16
    python benchmarks/paper_speed.py --iterations 3 --device cuda     # on a GPU, where there is one

`--cnn-batch` shrinks the CNN's batch where the preset's does not fit in memory (the CPU's throughput per
image hardly depends on it past ~16); the peak RSS of the run is printed.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time

import numpy as np
import torch

from roadsense import config
from roadsense.vision.autoencoder import TiedAutoencoder
from roadsense.vision.torch_utils import autocast, describe, retain_freed_memory, to_tensor
from roadsense.vision.train import (autoencoder_optimiser, autoencoder_step, build_classifier, classifier_optimiser,
                                    classifier_step, decode_uint8)

DECODE_BATCH = 256  # vision.stages.decode


def timed(step, iterations: int, warmup: int, sync) -> tuple[float, float]:
    """Median wall and process-CPU seconds of one call of `step` over `iterations` timed calls."""
    for _ in range(warmup):
        step()
    sync()
    wall, cpu = [], []
    for _ in range(iterations):
        t0, c0 = time.perf_counter(), time.process_time()
        step()
        sync()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def steps(cfg, variant: str, device: torch.device, cnn_batch: int = 0) -> dict[str, tuple[int, object]]:
    """The vision code's inner steps at `variant` (a precision; '+cl' = the CNN's weights in channels_last too: its
    activations already are, to_tensor's layout), on random uint8 images: name -> (images per call, step())."""
    precision, channels_last = variant.removesuffix("+cl"), variant.endswith("+cl")
    retain_freed_memory()   # as torch_utils.setup does in every vision stage
    rng = np.random.default_rng(0)
    side, n_classes = cfg.data.image_size, len(cfg.roads)
    ae_cfg, cc = cfg.autoencoder, cfg.classifier
    cnn_batch = cnn_batch or cc.batch_size

    def images(n):
        return rng.integers(0, 256, (n, side, side, 3), dtype=np.uint8)

    torch.manual_seed(0)
    ae = TiedAutoencoder(side * side * 3, ae_cfg.hidden, init_seed=ae_cfg.seed).to(device)
    ae_cfg = ae_cfg.model_copy(update={"precision": precision})
    ae_opt = autoencoder_optimiser(ae, ae_cfg)
    ae_batch = images(ae_cfg.batch_size)

    def ae_step():  # train.train_autoencoder's loop body
        autoencoder_step(ae, ae_opt, to_tensor(ae_batch, device), ae_cfg)

    dec_batch = images(DECODE_BATCH)

    def decode_step():
        ae.eval()
        decode_uint8(ae, dec_batch, device, precision)

    net = build_classifier(cc, n_classes, side).to(device)
    if channels_last:
        net = net.to(memory_format=torch.channels_last)
    opt = classifier_optimiser(net, cc)
    cnn_batch_u8, labels = images(cnn_batch), torch.from_numpy(rng.integers(0, n_classes, cnn_batch)).to(device)

    def cnn_step():  # train.train_classifier's loop body
        classifier_step(net, opt, to_tensor(cnn_batch_u8, device), labels, precision)
    cnn_step.net = net   # (its gradients after a call: what roofline.py's optimiser timing steps on)

    @torch.no_grad()
    def eval_step():  # train.predict's loop body
        net.eval()
        with autocast(device, precision):
            logits = net(to_tensor(cnn_batch_u8, device))
        torch.softmax(logits.float(), dim=1).cpu()

    return {"autoencoder train": (ae_cfg.batch_size, ae_step), "decode": (DECODE_BATCH, decode_step),
            "CNN train": (cnn_batch, cnn_step), "CNN evaluate": (cnn_batch, eval_step)}


def measure(cfg, variant: str, device: torch.device, args, sync) -> dict[str, tuple[float, float]]:
    """(wall, CPU) seconds per image of each inner step at `variant`."""
    return {name: per_image(batch, timed(step, args.iterations, args.warmup, sync))
            for name, (batch, step) in steps(cfg, variant, device, args.cnn_batch).items()}


def per_image(batch: int, seconds: tuple[float, float]) -> tuple[float, float]:
    return seconds[0] / batch, seconds[1] / batch


def projection(cfg, ips: dict[str, float]) -> dict[str, float]:
    """Seconds per torch stage of the preset's DAG at these images/s (the preset's counts)."""
    n_classes = len(cfg.roads)
    n_train, n_val = cfg.augment.train_per_class * n_classes, cfg.augment.val_per_class * n_classes
    cc = cfg.classifier
    iterations = cc.epochs * math.ceil(n_train / cc.batch_size)
    val_passes = iterations // cc.val_every + (iterations % cc.val_every != 0)  # and one at the end
    cnn = cc.epochs * n_train / ips["CNN train"] + val_passes * n_val / ips["CNN evaluate"]
    return {"autoencoder": cfg.autoencoder.epochs * n_train / ips["autoencoder train"],
            "decode": (n_train + n_val) / ips["decode"],
            "classifier": cnn,
            "evaluate": n_val / ips["CNN evaluate"],
            "ablation (second CNN)": cnn + n_val / ips["CNN evaluate"]}


def _dur(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 600 else f"{seconds / 60:.1f} min"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=2, help="timed iterations per step")
    ap.add_argument("--warmup", type=int, default=1, help="untimed iterations before them")
    ap.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    ap.add_argument("--precision", default="fp32,bf16", help="comma-separated: fp32, bf16, auto; a '+cl' suffix "
                    "also puts the CNN's weights in channels_last")
    ap.add_argument("--preset", default="paper", help="conf/preset/<name>.yaml (default: paper)")
    ap.add_argument("--threads", type=int, default=2, help="CPU threads (torch.set_num_threads)")
    ap.add_argument("--cnn-batch", type=int, default=0, help="CNN batch (0 = the preset's)")
    args = ap.parse_args()
    cfg = config.load([f"preset={args.preset}"])
    if args.device == "cuda" and not torch.cuda.is_available():
        print("GPU: not measured (no CUDA device here)")
        return
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    name = torch.cuda.get_device_name() if device.type == "cuda" else f"CPU, {args.threads} threads"
    cnn_batch = args.cnn_batch or cfg.classifier.batch_size
    print(f"{args.preset} preset: {cfg.data.image_size} px, VGG16-BN width {cfg.classifier.width} (FC {cfg.classifier.fc_width}), "
          f"AE hidden {cfg.autoencoder.hidden}; batches AE {cfg.autoencoder.batch_size}, decode {DECODE_BATCH}, "
          f"CNN {cnn_batch}{'' if cnn_batch == cfg.classifier.batch_size else f' (preset: {cfg.classifier.batch_size})'}; "
          f"{name}; median of {args.iterations} after {args.warmup} warm-up")
    cpu = device.type == "cpu"
    load0 = os.getloadavg()[0] if cpu else None
    totals, cpu_totals = {}, {}
    for precision in args.precision.split(","):
        per = measure(cfg, precision, device, args, sync)
        ips = {k: 1 / wall for k, (wall, _) in per.items()}
        stages = projection(cfg, ips)
        totals[precision] = sum(stages.values())
        print(f"[{precision}: {describe(precision.removesuffix('+cl'), device)}] images/s: "
              + ", ".join(f"{k} {v:.2f}" for k, v in ips.items()), flush=True)
        print("    projected: " + ", ".join(f"{k} {_dur(v)}" for k, v in stages.items())
              + f"; torch stages of the DAG {totals[precision] / 3600:.2f} h", flush=True)
        if cpu:  # a shared machine: what the same work costs with the threads' cores to itself
            alone = {k: args.threads / c for k, (_, c) in per.items()}
            cpu_totals[precision] = sum(projection(cfg, alone).values())
            print("    CPU time / threads (cores to itself): images/s "
                  + ", ".join(f"{k} {v:.2f}" for k, v in alone.items())
                  + f"; torch stages {cpu_totals[precision] / 3600:.2f} h; share of {args.threads} cores "
                  + ", ".join(f"{k} {c / w / args.threads:.0%}" for k, (w, c) in per.items()), flush=True)
    where = "GPU" if device.type == "cuda" else "CPU"
    print(f"projected torch-stage wall time on {where}: "
          + ", ".join(f"{p} {s / 3600:.2f} h" for p, s in totals.items())
          + ("" if not cpu else "; from CPU time / threads: "
             + ", ".join(f"{p} {s / 3600:.2f} h" for p, s in cpu_totals.items())
             + f"; load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"))
    if cpu:
        print("GPU: " + ("present: run again with --device cuda" if torch.cuda.is_available() else
                         "not measured (no CUDA device here)"))
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20:.1f} GB")


if __name__ == "__main__":
    main()

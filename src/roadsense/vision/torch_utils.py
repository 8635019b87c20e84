"""Device, threads, seeding, saving, batch conversion and precision (fp32 | bf16 autocast) shared by the vision stages."""

from __future__ import annotations

import ctypes
import os
import random

import numpy as np
import torch

from ..io import atomic_path


def retain_freed_memory() -> None:
    """Have glibc keep freed heap memory for the next allocation instead of handing it back to the kernel.

    By default it serves a block above a moving threshold (at most 32 MiB) by mmap, and trims the heap's free top,
    so a training step's multi-megabyte activations and gradients come as fresh pages, each faulted in and zeroed
    by the kernel, every step: about 8 000 page faults a default-preset CNN step. Kept, a step's memory is reused
    from the step before (`benchmarks/roofline.py --paired`: the CNN training step's share of the matmul peak with
    and without). The process's peak memory is unchanged; it is not given back until the stage ends. No effect
    where the C library is not glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return
    M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
    mallopt(M_MMAP_THRESHOLD, 32 << 20)    # glibc's largest: blocks above it (paper-size activations) still mmap
    mallopt(M_TRIM_THRESHOLD, 1 << 30)
    mallopt(M_TOP_PAD, 64 << 20)


def setup(seed: int, device: str = "auto") -> torch.device:
    """Seed everything, pin torch to ROADSENSE_THREADS (threads.pin sets it for every stage, under both tools) and
    pick the device: CUDA when present (device=auto), else CPU, where runs are deterministic."""
    retain_freed_memory()
    threads = os.environ.get("ROADSENSE_THREADS")
    if threads:
        torch.set_num_threads(int(threads))
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    dev = torch.device("cuda" if device == "cuda" or (device == "auto" and torch.cuda.is_available()) else "cpu")
    if dev.type == "cpu":
        # what torch.use_deterministic_algorithms(True) does, less its import of torch._inductor.config (for
        # inductor's own flag, read only by torch.compile, which this project never calls): 0.86 s of the
        # stages that only run models (decode, evaluate, control); a training pays it in torch.optim anyway
        torch._C._set_deterministic_algorithms(True)
    return dev


def save(obj, path) -> None:
    """torch.save, atomically, with bytes that depend on `obj` only: torch.save names the zip's root folder
    after the file it writes to, and atomic_path's temp name is random (so every run's model.pt differed,
    and DVC saw a change); written through a file object the folder is always `archive`."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        torch.save(obj, fh)


def to_tensor(batch_u8: np.ndarray, device: torch.device) -> torch.Tensor:
    """uint8 (B, H, W, 3) -> float (B, 3, H, W) in [0, 1], in channels_last memory (the permuted NHWC
    storage): the convs keep that layout through the net, so no explicit channels_last is needed (an NCHW
    copy measured slower in fp32 and bf16; weights in channels_last too: benchmarks/paper_speed.py '+cl')."""
    t = torch.from_numpy(np.ascontiguousarray(batch_u8)).to(device, non_blocking=True)
    return t.permute(0, 3, 1, 2).float().div_(255.0)


def to_uint8(batch: torch.Tensor) -> np.ndarray:
    """float (B, 3, H, W) in [0, 1] -> uint8 (B, H, W, 3)."""
    return (batch.clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


CPUINFO = "/proc/cpuinfo"
BF16_FLAGS = ("amx_bf16", "avx512_bf16")  # the CPU matrix / vector units oneDNN runs bf16 convs and matmuls on


def cpu_has_bf16(cpuinfo: str | None = None) -> bool:
    """Whether this CPU has AMX-BF16 or AVX512-BF16 (the kernel's flags in /proc/cpuinfo; no file: no)."""
    if cpuinfo is None:
        try:
            cpuinfo = open(CPUINFO).read()
        except OSError:
            return False
    flags = {f for line in cpuinfo.splitlines() if line.startswith("flags") for f in line.split(":", 1)[-1].split()}
    return any(f in flags for f in BF16_FLAGS)


def uses_bf16(precision: str, device: torch.device) -> bool:
    """precision (auto | fp32 | bf16) on `device`: auto = bf16 on CUDA and on CPUs with bf16 units, else fp32."""
    if precision == "auto":
        return device.type == "cuda" or cpu_has_bf16()
    return precision == "bf16"


def autocast(device: torch.device, precision: str):
    """bf16 mixed precision where `precision` resolves to bf16 (weights and optimiser state stay fp32);
    a no-op otherwise, so the fp32 path is exactly the plain one."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=uses_bf16(precision, device))


def describe(precision: str, device: torch.device) -> str:
    """What a stage prints: the precision it resolved to and why."""
    resolved = "bf16" if uses_bf16(precision, device) else "fp32"
    return f"{resolved} on {device.type}" + (" (precision=auto)" if precision == "auto" else "")

"""Device, threads, seeding and batch conversion shared by the vision stages."""

from __future__ import annotations

import os
import random

import numpy as np
import torch


def setup(seed: int, device: str = "auto") -> torch.device:
    """Seed everything, pin torch to ROADSENSE_THREADS (threads.pin sets it for every stage, under both tools) and
    pick the device: CUDA when present (device=auto), else CPU, where runs are deterministic."""
    threads = os.environ.get("ROADSENSE_THREADS")
    if threads:
        torch.set_num_threads(int(threads))
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    dev = torch.device("cuda" if device == "cuda" or (device == "auto" and torch.cuda.is_available()) else "cpu")
    if dev.type == "cpu":
        torch.use_deterministic_algorithms(True)
    return dev


def to_tensor(batch_u8: np.ndarray, device: torch.device) -> torch.Tensor:
    """uint8 (B, H, W, 3) -> float (B, 3, H, W) in [0, 1]."""
    t = torch.from_numpy(np.ascontiguousarray(batch_u8)).to(device, non_blocking=True)
    return t.permute(0, 3, 1, 2).float().div_(255.0)


def to_uint8(batch: torch.Tensor) -> np.ndarray:
    """float (B, 3, H, W) in [0, 1] -> uint8 (B, H, W, 3)."""
    return (batch.clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


def autocast(device: torch.device):
    """bf16 mixed precision on CUDA, a no-op on CPU."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=device.type == "cuda")

"""Calibrated probabilities: temperature scaling (Guo et al. 2017: one scalar T fitted on validation logits) and
the expected calibration error over equal-width confidence bins, for every recogniser (camera and response)."""

from __future__ import annotations

import numpy as np


def temperature(val_logits: np.ndarray, y: np.ndarray, independent: int | None = None) -> float:
    """The T > 0 that minimises the validation NLL of softmax(logits / T) (L-BFGS on log T), but never sharper than
    a mean validation confidence of 1 - 1/(N + 2), Laplace's estimate of the accuracy when all N are right: where
    every validation sample is right the NLL falls without limit as T -> 0 (T = 0.065 on separable toy logits,
    probabilities of 1 - 1e-30 that no filter downstream could outweigh), and N samples cannot support more.
    independent: N when the rows are not independent samples (the windows of a drive share its road: N = drives);
    default, the rows."""
    import torch
    from torch import nn

    z, yt = torch.as_tensor(val_logits, dtype=torch.float64), torch.as_tensor(y)
    log_t = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([log_t], max_iter=200, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = nn.functional.cross_entropy(z / log_t.exp(), yt)
        loss.backward()
        return loss

    opt.step(closure)
    n = len(y) if independent is None else independent
    return _no_sharper(np.asarray(val_logits, dtype=np.float64), float(log_t.detach().exp()), 1.0 - 1.0 / (n + 2))


def _no_sharper(z: np.ndarray, t: float, cap: float) -> float:
    """t, or the smallest T above it whose mean top probability is at most `cap` (it falls as T grows)."""
    def conf(t_):
        return float(softmax(z, t_).max(axis=1).mean())

    if not len(z) or conf(t) <= cap:
        return t
    lo, hi = t, 2.0 * t
    while conf(hi) > cap:
        lo, hi = hi, 2.0 * hi
    for _ in range(60):       # bisection on log T
        mid = float(np.sqrt(lo * hi))
        lo, hi = (mid, hi) if conf(mid) > cap else (lo, mid)
    return hi


def log_probs(prob: np.ndarray) -> np.ndarray:
    """Probabilities back to logits up to a constant per row (what temperature() and softmax() take)."""
    return np.log(prob + 1e-30)


def rescaled(prob: np.ndarray, t: float) -> np.ndarray:
    """softmax(logits / t) from the softmax(logits) a recogniser returns."""
    return softmax(log_probs(prob), t)


def softmax(z: np.ndarray, t: float = 1.0) -> np.ndarray:
    z = z / t
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def reliability(prob: np.ndarray, y: np.ndarray, bins: int = 15) -> tuple[float, list[dict]]:
    """ECE (sum over bins of |accuracy - confidence| x share of windows) and the per-bin table behind it. A row whose
    top probability is shared (a frame with no evidence: uniform) is a guess among the tied roads, right 1 / (ties)
    of the time when the truth is one of them: argmax's tie-break to the first road would count it right exactly when
    the truth is road 0."""
    conf = prob.max(axis=1)
    top = prob == conf[:, None]
    hit = top[np.arange(len(y)), y] / top.sum(axis=1)
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(conf, edges[1:-1]), 0, bins - 1)
    rows, ece = [], 0.0
    for b in range(bins):
        sel = which == b
        if sel.any():
            acc, c = float(hit[sel].mean()), float(conf[sel].mean())
            ece += sel.mean() * abs(acc - c)
            rows.append({"bin_lo": edges[b], "bin_hi": edges[b + 1], "n": int(sel.sum()), "accuracy": acc,
                         "confidence": c})
    return float(ece), rows

"""Late fusion of the camera's and the response's calibrated road probabilities, filtered along the route.

A hidden Markov model over (road, frames since the road changed, camera working, response working):
- the road changes between frames with probability `change_p` (to any other road alike);
- each branch fails with probability `fail_p` a frame (one for both, or (camera, response)) and comes back with
  `recover_p`;
- a working branch's calibrated posterior p(road | frame) is a likelihood K p(road) (the training classes were
  balanced, so the prior is 1/K); a failed branch's output says nothing about the road (likelihood 1 for all);
- the response reads a window of the last `lag` frames: until the road has been the same for that long, its
  window holds the last road too and says nothing sure about this one (likelihood 1). The camera looks ahead.
A branch that keeps contradicting the other loses its weight: its "failed" state explains the contradiction better
than a road change does, so a confident, working branch wins. Without failure states (`fail_p = 0`) and lag 0
this is the plain product of the two branches, filtered.
"""

from __future__ import annotations

import numpy as np


def forward(cam: np.ndarray, resp: np.ndarray, change_p: float, fail_p, recover_p: float,
            weights=(1.0, 1.0), lag: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Filtered road posteriors (frames, K) and each branch's probability of working (frames, 2), from the two
    branches' calibrated probabilities per frame (frames, K); a row of NaN is a frame the branch did not see.
    weights: the exponent on each branch's likelihood (the share of a frame's evidence counted as new), one per
    branch or one per branch and frame ((frames,) arrays; 0 is a frame with no evidence);
    lag: the frames a response window spans (0: it describes the current road at once)."""
    n, k = cam.shape
    w_cam, w_resp = (np.broadcast_to(np.asarray(w, dtype=float), (n,)) for w in weights)
    fails = np.broadcast_to(np.asarray(fail_p, dtype=float), (2,))    # camera's, response's
    prior, flags = [], []
    for fp in fails:
        ok = recover_p / (fp + recover_p) if fp else 1.0          # the flag's stationary share of "working"
        prior.append(np.array([1.0 - ok, ok]))
        flags.append(np.array([[1 - recover_p, recover_p], [fp, 1 - fp]]))   # [from failed, from working] -> to
    alpha = np.zeros((k, lag + 1, 2, 2))                          # road, frames since a change (capped), flags
    alpha[:, lag] = np.full(k, 1.0 / k)[:, None, None] * prior[0][:, None] * prior[1][None, :]
    posts, working = np.empty((n, k)), np.empty((n, 2))
    for i in range(n):
        if i:
            stay = alpha
            if lag:   # one frame older; the last slot holds every road settled for `lag` frames or more
                stay = np.concatenate([np.zeros_like(alpha[:, :1]), alpha[:, :-1]], axis=1)
                stay[:, lag] += alpha[:, lag]
            left = alpha.sum(axis=1)                              # (k, flags): what leaves each road
            alpha = (1 - change_p) * stay
            alpha[:, 0] += change_p * (left.sum(axis=0, keepdims=True) - left) / max(k - 1, 1)
            alpha = np.einsum("kgab,ac,bd->kgcd", alpha, flags[0], flags[1])
        like = np.ones_like(alpha)
        if not np.isnan(cam[i]).any():
            like[:, :, 1, :] *= ((k * cam[i]) ** w_cam[i])[:, None, None]
        if not np.isnan(resp[i]).any():
            like[:, lag, :, 1] *= ((k * resp[i]) ** w_resp[i])[:, None]
        alpha = alpha * like
        alpha /= alpha.sum()
        posts[i] = alpha.sum(axis=(1, 2, 3))
        working[i] = alpha[:, :, 1, :].sum(), alpha[:, :, :, 1].sum()
    return posts, working

"""Late fusion of the camera's and the response's calibrated road probabilities, filtered along the route.

A hidden Markov model over (road, frames since the road changed, each camera view working, response working):
- the road changes between frames with probability `change_p` (to any other road alike);
- each branch fails with probability `fail_p` a frame (one for both, or (camera, response)) and comes back with
  `recover_p`; the camera may be read in several views (the frame as it comes, and mapped: camera.mapped_view),
  each a branch with its own flag at the camera's rate, since a view can fail where another does not (fog
  misleads the frame as it comes, not the mapped one);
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
    """Filtered road posteriors (frames, K) and each branch's probability of working (frames, views + 1: the camera's
    views, then the response), from the branches' calibrated probabilities per frame: cam (frames, K) or
    (frames, views, K), resp (frames, K); a row of NaN is a frame the branch did not see.
    weights: the exponent on each branch's likelihood (the share of a frame's evidence counted as new): (camera's,
    response's), each one number or one per frame ((frames,) arrays; 0 is a frame with no evidence), the camera's
    also one per frame and view ((frames, views));
    lag: the frames a response window spans (0: it describes the current road at once)."""
    cams = cam[:, None] if cam.ndim == 2 else cam
    n, views, k = cams.shape
    w = np.asarray(weights[0], dtype=float)
    w_cam = np.broadcast_to(w if w.ndim == 2 else np.broadcast_to(w, (n,))[:, None], (n, views))
    w_resp = np.broadcast_to(np.asarray(weights[1], dtype=float), (n,))
    fails = np.broadcast_to(np.asarray(fail_p, dtype=float), (2,))    # camera's (each view), response's
    prior, flags = np.ones(1), np.ones((1, 1))
    for fp in [fails[0]] * views + [fails[1]]:
        ok = recover_p / (fp + recover_p) if fp else 1.0          # the flag's stationary share of "working"
        prior = np.kron(prior, [1.0 - ok, ok])
        flags = np.kron(flags, [[1 - recover_p, recover_p], [fp, 1 - fp]])   # [from failed, from working] -> to
    # the joint flag state s: one bit per branch, the first view the most significant, the response the least
    works = (np.arange(2 ** (views + 1))[:, None] >> np.arange(views, -1, -1)[None, :]) & 1 == 1   # (states, branches)
    alpha = np.zeros((k, lag + 1, len(prior)))                    # road, frames since a change (capped), flags
    alpha[:, lag] = np.full(k, 1.0 / k)[:, None] * prior[None, :]
    posts, working = np.empty((n, k)), np.empty((n, views + 1))
    for i in range(n):
        if i:
            stay = alpha
            if lag:   # one frame older; the last slot holds every road settled for `lag` frames or more
                stay = np.concatenate([np.zeros_like(alpha[:, :1]), alpha[:, :-1]], axis=1)
                stay[:, lag] += alpha[:, lag]
            left = alpha.sum(axis=1)                              # (k, flags): what leaves each road
            alpha = (1 - change_p) * stay
            alpha[:, 0] += change_p * (left.sum(axis=0, keepdims=True) - left) / max(k - 1, 1)
            alpha = alpha @ flags
        like = np.ones_like(alpha)
        for v in range(views):
            if not np.isnan(cams[i, v]).any():
                like[:, :, works[:, v]] *= ((k * cams[i, v]) ** w_cam[i, v])[:, None, None]
        if not np.isnan(resp[i]).any():
            like[:, lag, works[:, -1]] *= ((k * resp[i]) ** w_resp[i])[:, None]
        alpha = alpha * like
        alpha /= alpha.sum()
        posts[i] = alpha.sum(axis=(1, 2))
        working[i] = [alpha[:, :, works[:, b]].sum() for b in range(views + 1)]
    return posts, working

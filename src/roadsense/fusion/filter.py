"""Late fusion of the camera's and the response's calibrated road probabilities, filtered along the route.

A hidden Markov model over (road, frames since the road changed, camera working, response working):
- the road changes between frames with probability `change_p` (to any other road alike);
- each branch fails with probability `fail_p` a frame (one for both, or (camera, response)) and comes back with
  `recover_p`;
- a working branch's calibrated posterior p(road | frame) is a likelihood K p(road) (the training classes were
  balanced, so the prior is 1/K); a failed branch's output says nothing about the road (likelihood 1 for all);
- the response reads a window of the last `lag` frames: until the road has been the same for that long, its
  window holds the last road too. The state keeps the road it left (`g` frames ago, g < lag), and the window's
  output is read as a window on the last road or on this one in proportion to its share on each ((lag - g) / lag and
  g / lag): a window that still reads the last road confirms the change instead of holding the filter on the old
  road (counted as no evidence, it did: the old road explained it fully and the new one not at all). The camera looks
  ahead.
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
    move = (1.0 - np.eye(k)) / max(k - 1, 1)                      # move[p, r]: a change from road p lands on r
    share = (np.arange(lag) / lag)[:, None] if lag else np.zeros((0, 1))   # the window's share on the new road
    # settled[r, cam flag, resp flag]: on road r for `lag` frames or more; recent[p, r, g, ...]: on r for g < lag
    # frames, after road p
    settled = np.full(k, 1.0 / k)[:, None, None] * prior[0][:, None] * prior[1][None, :]
    recent = np.zeros((k, k, lag, 2, 2))
    posts, working = np.empty((n, k)), np.empty((n, 2))
    for i in range(n):
        if i:
            on = settled + recent.sum(axis=(0, 2))                # (k, flags): the mass on each road
            if lag:
                left = recent[:, :, -1].sum(axis=0)
                recent = np.concatenate([change_p * (on[:, None] * move[:, :, None, None])[:, :, None],
                                         (1 - change_p) * recent[:, :, :-1]], axis=2)
                settled = (1 - change_p) * (settled + left)
            else:
                settled = (1 - change_p) * settled + change_p * np.einsum("pab,pr->rab", on, move)
            settled = np.einsum("kab,ac,bd->kcd", settled, flags[0], flags[1])
            recent = np.einsum("pkgab,ac,bd->pkgcd", recent, flags[0], flags[1])
        if not np.isnan(cam[i]).any():
            lc = (k * cam[i]) ** w_cam[i]
            settled[:, 1, :] *= lc[:, None]
            recent[:, :, :, 1, :] *= lc[None, :, None, None]
        if not np.isnan(resp[i]).any():
            lr = k * resp[i]
            settled[:, :, 1] *= (lr ** w_resp[i])[:, None]
            mixed = (1 - share)[None, None, :, 0] * lr[:, None, None] + share[None, None, :, 0] * lr[None, :, None]
            recent[..., 1] *= (mixed ** w_resp[i])[..., None]
        z = settled.sum() + recent.sum()
        settled, recent = settled / z, recent / z
        posts[i] = settled.sum(axis=(1, 2)) + recent.sum(axis=(0, 2, 3, 4))
        working[i] = (settled[:, 1, :].sum() + recent[:, :, :, 1, :].sum(),
                      settled[:, :, 1].sum() + recent[..., 1].sum())
    return posts, working

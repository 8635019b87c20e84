"""How much of the camera's evidence the fused filter counts, frame by frame.

Three things the filter's frames do not say by themselves:
- a photo shown over several frames is one observation, not several: each of its frames carries 1 / (frames showing
  it) of the camera's evidence (`per_photo`);
- a camera gone wrong stays confident (fog, dirt: the camera study's ECE), so its probabilities cannot say it has
  failed. Its agreement with the response can: the expected agreement sum_r cam[r] ref[r] with the response-only
  filter's posterior `ref`, averaged over the last `agreement_s` (`agreement`), is the clean camera's on validation
  routes when it works and 1/K (chance) when its roads are unrelated to the road. The camera's weight falls linearly
  from 1 at `scale` x the clean agreement's height above chance to 0 at chance (`camera_trust`);
- the response's windows overlap, so each frame counts a share of one (`response_evidence`) beside a camera frame,
  and more on a frame the camera's gate refused, the whole once the camera has given nothing for `agreement_s`
  (`response_weight`);
- a camera read in several views (the frame as it comes, and mapped: camera.mapped_view) gives each view 1 / views
  of the frame's evidence and its own trust, measured against the clean level of that view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .filter import forward


def photo_runs(photos: np.ndarray) -> np.ndarray:
    """(frames,) the index of each frame's run of consecutive frames showing one photo: 0, 0, 0, 1, 1, 2, ..."""
    photos = np.asarray(photos)
    return np.cumsum(np.r_[True, photos[1:] != photos[:-1]]) - 1 if photos.size else np.zeros(0, int)


def per_photo(photos: np.ndarray) -> np.ndarray:
    """(frames,) 1 / the length of the run of consecutive frames showing each frame's photo."""
    run = photo_runs(photos)
    return 1.0 / np.bincount(run)[run] if run.size else np.zeros(0)


def agreement(cam: np.ndarray, ref: np.ndarray, frames: float) -> np.ndarray:
    """(frames,) exponential average over ~`frames` frames of sum_r cam[r] ref[r]; frames where either is missing
    (NaN) keep the last value, NaN before the first."""
    out = np.full(len(cam), np.nan)
    seen = ~(np.isnan(cam).any(axis=1) | np.isnan(ref).any(axis=1))
    g, cur = 1.0 / max(frames, 1.0), np.nan
    for i in range(len(cam)):
        if seen[i]:
            x = float(cam[i] @ ref[i])
            cur = x if np.isnan(cur) else cur + g * (x - cur)
        out[i] = cur
    return out


def camera_trust(agree: np.ndarray, clean_agreement: float, k: int, scale: float | None) -> np.ndarray:
    """(frames,) in [0, 1]: 1 from `scale` x the clean camera's agreement height above chance (1/k), down to 0 at
    chance; 1 before the first agreement and when scale is None (no check)."""
    if scale is None:
        return np.ones(len(agree))
    height = scale * (clean_agreement - 1.0 / k)
    if not height > 0:   # no better than chance on validation (or never seen there): nothing to fall from
        return np.ones(len(agree))
    return np.clip((np.nan_to_num(agree, nan=clean_agreement) - 1.0 / k) / height, 0.0, 1.0)


def response_weight(evidence: float, seen: np.ndarray, frames: float) -> np.ndarray:
    """(frames,) the response's exponent: `evidence` on frames the camera sees; on a frame it gives nothing (gated),
    from `evidence` up to the whole window (1) in proportion to the share of the last `frames` frames (this one
    included; the trust's agreement span) that gave nothing. The discount keeps a working camera from being outvoted
    by the response's overlapping windows; a camera out for the whole span is no longer there to outvote, and the
    response counts as in the response-only filter (reference()). A camera gated now and then (a dead band, a glare
    on one photo in three) is still a working camera whose evidence the filter carries: counted whole on each of its
    gaps, the response pulled the fused car below the camera (blackout/1, docs/science.md). Counting the response
    whole also where the trust check distrusts the camera was tried: the fit's criterion preferred not (on the
    clean camera the trust dips whenever the response errs, and the response took over)."""
    n = max(int(round(frames)), 1)
    gone = np.cumsum(~seen, dtype=float)
    gone[n:] -= gone[:-n].copy()
    share = gone / np.minimum(np.arange(1, len(seen) + 1), n)
    return np.where(seen, evidence, evidence + (1.0 - evidence) * share)


def reference(resp: np.ndarray, rates, lag: int) -> np.ndarray:
    """The response-only filter's posteriors (frames, K) that the camera's agreement is measured against (NaN
    before the first response window). Every frame counted whole: the filter that follows the response best alone."""
    change_p, fail_p, recover_p = rates
    ref, _ = forward(np.full_like(resp, np.nan), resp, change_p, fail_p, recover_p, (1.0, 1.0), lag)
    ref[np.isnan(resp).any(axis=1)] = np.nan
    return ref


def clean_agreement(cams: list[np.ndarray], refs: list[np.ndarray]) -> float:
    """The mean per-frame agreement sum_r cam[r] ref[r] over routes (frames where both are present)."""
    x = np.concatenate([(c * r).sum(axis=1) for c, r in zip(cams, refs)])
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


@dataclass(frozen=True)
class Weighting:
    """One choice of the fused filter's evidence weights (fitted on validation routes: fusion.fit)."""
    response_evidence: float
    trust_scale: float | None
    agreement_s: float

    def fuse(self, cam: np.ndarray, resp: np.ndarray, ref: np.ndarray, photos: np.ndarray, rates, lag: int,
             frame_rate_hz: float, camera_evidence: float, clean, camera_factor=None) -> np.ndarray:
        """Filtered posteriors (frames, K) of the camera (frames, K), or its views (frames, views, K) (NaN rows:
        gated), and the response, the camera's frames weighted per photo and each view by its trust against `ref`
        (reference()); the views of one frame share its evidence (each counts 1 / views of it: one photo seen twice
        is one observation). `clean`: each view's clean agreement on validation routes (clean_agreement()), one
        number for one view. camera_factor: an extra (frames,) weight in [0, 1] on the camera's frames (0: as if
        gated), for what-if studies of other failure checks (benchmarks/fusion_gap.py)."""
        change_p, fail_p, recover_p = rates
        views = cam[:, None] if cam.ndim == 2 else cam
        seen = ~np.isnan(views[:, 0]).any(axis=1)   # a gated frame: no camera evidence (the gate is the frame's)
        if camera_factor is not None:
            seen &= camera_factor > 0
        w_frame = camera_evidence / views.shape[1] * per_photo(photos) * seen * \
            (1.0 if camera_factor is None else camera_factor)
        w_cam = np.empty(views.shape[:2])
        for v, level in enumerate(np.broadcast_to(np.asarray(clean, dtype=float), views.shape[1:2])):
            w_cam[:, v] = w_frame
            if self.trust_scale is not None:
                agree = agreement(views[:, v], ref, self.agreement_s * frame_rate_hz)
                w_cam[:, v] *= camera_trust(agree, float(level), views.shape[2], self.trust_scale)
        w_resp = response_weight(self.response_evidence, seen, self.agreement_s * frame_rate_hz)
        post, _ = forward(views, resp, change_p, fail_p, recover_p, (w_cam, w_resp), lag)
        return post

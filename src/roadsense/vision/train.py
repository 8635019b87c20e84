"""Training loops: the tied autoencoder (unsupervised, train split only) and the VGG classifier
(checkpoint every epoch; a restarted run resumes from the last checkpoint)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from ..io import remove_stale_temps
from .autoencoder import TiedAutoencoder, decay_term, psnr, reconstruction_loss
from .shards import ShardDataset
from .torch_utils import autocast, save, to_tensor, to_uint8
from .vgg import VGG16BN


def train_autoencoder(ae_cfg, train: ShardDataset, device, log=print, start=None) -> tuple[TiedAutoencoder, list[dict]]:
    """`start(model)`, when given, loads the weights training starts from (classifier.init) instead of ae_cfg.init."""
    h, w, c = train.image_shape
    model = TiedAutoencoder(h * w * c, ae_cfg.hidden, init_seed=ae_cfg.seed)
    if start is not None:
        start(model)
        log("AE init: the weights of classifier.init")
    elif ae_cfg.init == "pca_staircase":
        pick = np.random.default_rng(ae_cfg.seed).permutation(len(train))[: ae_cfg.init_samples]
        coded = model.init_pca_staircase(to_tensor(np.stack([train[int(i)][0] for i in np.sort(pick)]), "cpu"))
        log(f"AE init: {coded} principal directions from {len(pick)} training images")
    model = model.to(device)
    opt = autoencoder_optimiser(model, ae_cfg)
    history = []
    for epoch in range(ae_cfg.epochs):
        losses, psnrs = [], []
        batches = train.batches(ae_cfg.batch_size, shuffle=True, seed=ae_cfg.seed, epoch=epoch)
        for xb, _ in tqdm(batches, total=-(-len(train) // ae_cfg.batch_size), desc=f"AE epoch {epoch + 1}",
                          unit="batch", mininterval=2.0):
            x = to_tensor(xb, device)
            loss, recon = autoencoder_step(model, opt, x, ae_cfg)
            losses.append(loss)
            psnrs.append(psnr(x, recon))
        history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "psnr_db": float(np.mean(psnrs))})
        log(f"AE epoch {epoch + 1}: loss {history[-1]['loss']:.3f}, PSNR {history[-1]['psnr_db']:.2f} dB")
    return model, history


def autoencoder_optimiser(model: TiedAutoencoder, ae_cfg) -> torch.optim.Adam:
    """Adam, J's weight decay on W applied by the optimiser (Adam's weight_decay adds lambda W to the gradient:
    the gradient of lambda/2 ||W||^2, without a W-sized square and its backward in the graph), fused (one kernel
    over all parameters instead of a chain of element-wise ops over 50 M weights). Together 2.4x faster a default
    step (benchmarks/roofline.py, docs/benchmarks.md)."""
    return torch.optim.Adam([{"params": [model.W], "weight_decay": ae_cfg.weight_decay},
                             {"params": [model.p, model.q], "weight_decay": 0.0}], lr=ae_cfg.lr, fused=True)


def autoencoder_step(model: TiedAutoencoder, opt, x, ae_cfg) -> tuple[float, torch.Tensor]:
    """One training step on batch `x`: J before the step (data term + lambda/2 ||W||^2) and the reconstruction."""
    model.train()
    with autocast(x.device, ae_cfg.precision):
        recon = model(x)
    data = reconstruction_loss(x, recon.float())
    opt.zero_grad(set_to_none=True)
    data.backward()
    with torch.no_grad():
        loss = float(data) + float(decay_term(model, ae_cfg.weight_decay))   # W before the step, as data was
    opt.step()
    return loss, recon.detach()


@torch.no_grad()
def decode_stream(model: TiedAutoencoder, data: ShardDataset, batch_size: int, device, precision: str):
    """(decoded uint8 image, label) for every sample, in stored order (the CNN's 'decoded' input)."""
    model.eval()
    for xb, yb in data.batches(batch_size, shuffle=False):
        for img, label in zip(decode_uint8(model, xb, device, precision), yb):
            yield img, int(label)


@torch.no_grad()
def decode_uint8(model: TiedAutoencoder, batch_u8: np.ndarray, device, precision: str) -> np.ndarray:
    """uint8 images through the autoencoder, back to uint8: the one decoding path (decode stage, recogniser)."""
    with autocast(device, precision):
        recon = model(to_tensor(batch_u8, device))
    return to_uint8(recon.float())


def build_classifier(cc, n_classes: int, image_size: int) -> VGG16BN:
    return VGG16BN(n_classes, input_size=image_size, width=cc.width, fc_width=cc.fc_width, dropout=cc.dropout)


@torch.no_grad()
def predict(model, data: ShardDataset, batch_size: int, device, precision: str) -> tuple[np.ndarray, np.ndarray]:
    """Class probabilities (N, C) and labels for every sample, in stored order."""
    model.eval()
    probs, labels = [], []
    for xb, yb in data.batches(batch_size, shuffle=False):
        with autocast(device, precision):
            logits = model(to_tensor(xb, device))
        probs.append(torch.softmax(logits.float(), dim=1).cpu().numpy())
        labels.append(yb)
    return np.concatenate(probs), np.concatenate(labels)


def _val_point(model, val, batch_size, device, precision) -> tuple[float, float]:
    probs, labels = predict(model, val, batch_size, device, precision)
    loss = F.nll_loss(torch.log(torch.from_numpy(probs).clamp_min(1e-12)), torch.from_numpy(labels)).item()
    return loss, float((probs.argmax(1) == labels).mean())


def classifier_optimiser(model: nn.Module, cc) -> torch.optim.Adam:
    """Adam, torch's default loop: at the default preset (0.36 M weights) its step takes 3.0 ms of a ~125 ms training
    step and the fused kernel 0.6 ms (`benchmarks/roofline.py --profile 5`): 2 %, not worth a change of the trained
    numbers."""
    return torch.optim.Adam(model.parameters(), lr=cc.lr)


def classifier_step(model: nn.Module, opt, x, y, precision: str) -> tuple[torch.Tensor, torch.Tensor]:
    """One training step on batch (x, y): the loss and the logits, both before the step."""
    model.train()
    with autocast(x.device, precision):
        logits = model(x)
        loss = F.cross_entropy(logits.float(), y)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return loss.detach(), logits.detach()


def train_classifier(cc, train: ShardDataset, val: ShardDataset, device, checkpoint: Path,
                     log: Callable[[str], None] = print, start=None) -> tuple[VGG16BN, list[dict]]:
    """Adam with cosine decay on cross-entropy; history rows per iteration (train loss/acc) with val loss/acc every
    `val_every` iterations and at the end. Resumes from `checkpoint` if it exists; else `start(model)`, when given,
    loads the weights it starts from (classifier.init)."""
    model = build_classifier(cc, len(train.classes), train.image_shape[0]).to(device)
    if start is not None and not checkpoint.exists():
        start(model)
    opt = classifier_optimiser(model, cc)
    per_epoch = -(-len(train) // cc.batch_size)
    # cosine decay to zero over the run: without it the last epochs' BN/Adam noise swings validation
    # accuracy by tens of points between checks
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cc.epochs * per_epoch)
    start_epoch, iteration, history = 0, 0, []
    remove_stale_temps(checkpoint)  # a checkpoint write killed mid-way (kill -9)
    if checkpoint.exists():
        state = torch.load(checkpoint, map_location=device, weights_only=True)  # tensors and plain values only
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["rng"])
        start_epoch, iteration, history = state["epoch"], state["iteration"], state["history"]
        log(f"resuming from {checkpoint} after epoch {start_epoch} (iteration {iteration})")
    # training time counts across resumes: the clock starts as if the earlier runs' time had just passed
    clock0 = time.time() - (history[-1]["elapsed_s"] if history else 0.0)
    bar = tqdm(total=cc.epochs * per_epoch, initial=start_epoch * per_epoch, desc="CNN", unit="it", mininterval=2.0)
    for epoch in range(start_epoch, cc.epochs):
        t0 = time.time()
        for xb, yb in train.batches(cc.batch_size, shuffle=True, seed=cc.seed, epoch=epoch):
            x, y = to_tensor(xb, device), torch.from_numpy(yb).to(device)
            loss, logits = classifier_step(model, opt, x, y, cc.precision)
            sched.step()
            iteration += 1
            row = {"iteration": iteration, "epoch": epoch + 1, "train_loss": loss.item(),
                   "train_acc": (logits.argmax(1) == y).float().mean().item()}
            if iteration % cc.val_every == 0:
                row["val_loss"], row["val_acc"] = _val_point(model, val, cc.batch_size, device, cc.precision)
            row["elapsed_s"] = time.time() - clock0
            history.append(row)
            bar.update()
            bar.set_postfix(loss=f"{row['train_loss']:.3f}", refresh=False)
        save({"model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
              "rng": torch.get_rng_state(), "epoch": epoch + 1, "iteration": iteration, "history": history}, checkpoint)
        log(f"epoch {epoch + 1}/{cc.epochs}: {time.time() - t0:.1f} s, last train loss {history[-1]['train_loss']:.4f}"
            f" (checkpoint saved)")
    bar.close()
    if "val_loss" not in history[-1]:
        history[-1]["val_loss"], history[-1]["val_acc"] = _val_point(model, val, cc.batch_size, device, cc.precision)
        history[-1]["elapsed_s"] = time.time() - clock0
    return model, history

"""The trained models on disk: what the autoencoder and classifier stages save, and the one way to load
them back (decode, evaluate and the control stage all read them here)."""

from __future__ import annotations

import torch

from .. import paths
from ..io import InputError, atomic_path
from .autoencoder import TiedAutoencoder
from .train import build_classifier


def save_autoencoder(model: TiedAutoencoder) -> None:
    with atomic_path(paths.AE_MODEL) as tmp:
        torch.save({"state": model.state_dict(), "n_input": model.n_input, "hidden": model.n_hidden}, tmp)


def load_autoencoder(device) -> TiedAutoencoder:
    state = torch.load(paths.AE_MODEL, map_location=device, weights_only=False)
    model = TiedAutoencoder(state["n_input"], state["hidden"]).to(device)
    model.load_state_dict(state["state"])
    return model.eval()


def save_classifier(model, classes: list[str], image_size: int, cnn_input: str) -> None:
    with atomic_path(paths.CNN_MODEL) as tmp:
        torch.save({"state": model.state_dict(), "classes": classes, "image_size": image_size, "input": cnn_input},
                   tmp)


def load_classifier(cfg, device):
    """(model in eval mode, class names); refuses a model trained on the other input (by-hand runs only:
    in the DAG the classifier reruns first)."""
    state = torch.load(paths.CNN_MODEL, map_location=device, weights_only=False)
    if state["input"] != cfg.classifier.input:
        raise InputError(f"{paths.CNN_MODEL} was trained on {state['input']} images but classifier.input = "
                         f"{cfg.classifier.input}; run the classifier stage again")
    model = build_classifier(cfg.classifier, len(state["classes"]), state["image_size"]).to(device)
    model.load_state_dict(state["state"])
    return model.eval(), state["classes"]

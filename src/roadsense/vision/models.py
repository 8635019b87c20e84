"""The trained models on disk: what the autoencoder and classifier stages save, and the one way to load
them back (decode, evaluate and the control stage all read them here)."""

from __future__ import annotations

import pickle
from pathlib import Path

import torch

from .. import paths
from ..io import InputError, one_line
from .autoencoder import TiedAutoencoder
from .torch_utils import save
from .train import build_classifier


def load_weights(path, device) -> dict:
    """A saved model's dict of tensors and plain values. weights_only: a .pt may come from a DVC remote
    or another machine, and a full unpickle would run whatever code it names."""
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as exc:
        raise InputError(f"{path}: not a roadsense model file (refused by the weights-only loader: "
                         f"{one_line(exc, 200)})") from None


def save_autoencoder(model: TiedAutoencoder, auto_contrast: bool) -> None:
    save({"state": model.state_dict(), "n_input": model.n_input, "hidden": model.n_hidden,
          **({"auto_contrast": True} if auto_contrast else {})}, paths.AE_MODEL)   # as save_classifier


def load_autoencoder(device) -> TiedAutoencoder:
    state = load_weights(paths.AE_MODEL, device)
    model = TiedAutoencoder(state["n_input"], state["hidden"]).to(device)
    model.load_state_dict(state["state"])
    return model.eval()


def save_classifier(model, classes: list[str], image_size: int, cnn_input: str, auto_contrast: bool,
                    path=paths.CNN_MODEL) -> None:
    # the key only when on: a model saved with the option off is byte for byte what it was before the option
    save({"state": model.state_dict(), "classes": classes, "image_size": image_size, "input": cnn_input,
          **({"auto_contrast": True} if auto_contrast else {})}, path)


def load_classifier(cfg, device):
    """(model in eval mode, class names, image side in px); refuses a model trained on the other input or with
    the other data.auto_contrast (by-hand runs only: in the DAG the classifier reruns first)."""
    if not Path(paths.CNN_MODEL).is_file():
        raise InputError(f"{paths.CNN_MODEL}: no trained recogniser; run the pipeline first (snakemake -j2 evaluate)")
    state = load_weights(paths.CNN_MODEL, device)
    if state["input"] != cfg.classifier.input:
        raise InputError(f"{paths.CNN_MODEL} was trained on {state['input']} images but classifier.input = "
                         f"{cfg.classifier.input}; run the classifier stage again")
    if state.get("auto_contrast", False) != cfg.data.auto_contrast:   # models saved before the key: images as they came
        raise InputError(f"{paths.CNN_MODEL} was trained with data.auto_contrast = {state.get('auto_contrast', False)} "
                         f"but it is {cfg.data.auto_contrast}: pass that, or run the vision stages again")
    model = build_classifier(cfg.classifier, len(state["classes"]), state["image_size"]).to(device)
    try:
        model.load_state_dict(state["state"])
    except RuntimeError:   # torch lists every mismatched tensor; the cause is one of a few params
        raise InputError(f"{paths.CNN_MODEL} has another shape than classifier.width / fc_width / data.image_size "
                         f"build ({cfg.classifier.width} / {cfg.classifier.fc_width} / {state['image_size']} px): it "
                         "was trained with other params or preset; pass those, or run the classifier stage again") from None
    return model.eval(), list(state["classes"]), int(state["image_size"])


BATCH = 64    # images per forward pass of the recogniser (and of adaptation's statistics)


class Recogniser:
    """The trained autoencoder and CNN, loaded once: class probabilities for uint8 RGB images of the model's
    size (`image_size`), through exactly the CNN's training input path — the auto contrast map when
    data.auto_contrast, then the autoencoder and 8-bit quantisation as in the decode stage when
    classifier.input = decoded. Used by the camera stage, the closed loop and predict."""

    def __init__(self, cfg, seed: int):
        from .torch_utils import setup

        self.device = setup(seed, cfg.classifier.device)
        self.ae_precision, self.precision = cfg.autoencoder.precision, cfg.classifier.precision
        self.cnn, self.classes, self.image_size = load_classifier(cfg, self.device)
        self.ae = load_autoencoder(self.device) if cfg.classifier.input == "decoded" else None
        self.auto_contrast = cfg.data.auto_contrast   # load_classifier checked the model was trained so

    @torch.no_grad()
    def cnn_inputs(self, images_u8, progress: bool = False):
        """uint8 images as the CNN sees them: mapped to one mean and spread when data.auto_contrast (as the
        augment stage maps the training images), then decoded by the autoencoder (8-bit, as in the decode stage)
        when classifier.input = decoded."""
        import numpy as np
        from tqdm import tqdm

        from .exposure import auto_contrast
        from .train import decode_uint8

        if self.auto_contrast:
            images_u8 = auto_contrast(images_u8)
        if self.ae is None:
            return images_u8
        out = [decode_uint8(self.ae, images_u8[lo: lo + BATCH], self.device, self.ae_precision)
               for lo in tqdm(range(0, len(images_u8), BATCH), desc="decoding", unit="batch", disable=not progress,
                              mininterval=2.0)]
        return np.concatenate(out) if out else images_u8[:0]

    def batches(self, inputs_u8, order=None):
        """A function giving the CNN's input tensors of `inputs_u8` (cnn_inputs' output), BATCH at a time, in
        `order` (default: as stored): what adaptation iterates over."""
        import numpy as np

        from .torch_utils import to_tensor

        def gen():
            idx = np.arange(len(inputs_u8)) if order is None else order()
            for lo in range(0, len(idx), BATCH):
                yield to_tensor(inputs_u8[idx[lo: lo + BATCH]], self.device)
        return gen

    def autocast(self):
        from .torch_utils import autocast

        return autocast(self.device, self.precision)

    @torch.no_grad()
    def probabilities(self, inputs_u8, progress: bool = False):
        """Class probabilities of CNN inputs (cnn_inputs' output)."""
        import numpy as np
        from tqdm import tqdm

        from .torch_utils import to_tensor

        probs = [np.zeros((0, len(self.classes)), np.float32)]
        for lo in tqdm(range(0, len(inputs_u8), BATCH), desc="recognising", unit="batch", disable=not progress,
                       mininterval=2.0):
            with self.autocast():
                logits = self.cnn(to_tensor(inputs_u8[lo: lo + BATCH], self.device))
            probs.append(torch.softmax(logits.float(), dim=1).cpu().numpy())
        return np.concatenate(probs)

    def __call__(self, images_u8, progress: bool = False):
        return self.probabilities(self.cnn_inputs(images_u8, progress), progress)

    def with_features(self, images_u8):
        """(class probabilities, the features the CNN's last layer reads (N, fc_width)) of uint8 images: the
        probabilities exactly as __call__'s, the features from the same forward passes."""
        import numpy as np

        head = self.cnn.classifier[-1]
        feats = [np.zeros((0, head.in_features), np.float32)]
        hook = head.register_forward_hook(lambda _m, inputs, _out: feats.append(inputs[0].float().cpu().numpy()))
        try:
            probs = self(images_u8)
        finally:
            hook.remove()
        return probs, np.concatenate(feats)

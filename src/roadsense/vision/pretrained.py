"""Starting from a trained recogniser (classifier.init): sim-to-real fine-tuning, the autoencoder and the CNN trained
on real photos from the weights the generator's images gave them. `roadsense export-recogniser` writes the folder."""

from __future__ import annotations

import shutil
from pathlib import Path

from .. import paths
from ..io import InputError, atomic_path
from ..sources import resolve


def init_files(cfg) -> dict[str, str]:
    """{"autoencoder": file, "classifier": file} of classifier.init (relative to the project as given), or {}."""
    init = cfg.classifier.init
    return {} if init is None else {k: paths.fill(v, init=init.rstrip("/")) for k, v in paths.INIT_MODELS.items()}


def init_state(cfg, which: str, device) -> dict | None:
    """The saved model dict of classifier.init's `which` (autoencoder | classifier), or None without an init."""
    from .models import load_weights

    files = init_files(cfg)
    if not files:
        return None
    path = resolve(files[which])
    if not path.is_file():
        raise InputError(f"classifier.init = {cfg.classifier.init}: no {Path(files[which]).name} in it (expected the "
                         "folder `roadsense export-recogniser --out DIR` writes)")
    return load_weights(path, device)


def start_autoencoder(model, state: dict, cfg) -> None:
    if state.get("auto_contrast", False) != cfg.data.auto_contrast:   # checked here, before minutes of training
        raise InputError(f"classifier.init = {cfg.classifier.init}: its autoencoder was trained with "
                         f"data.auto_contrast = {state.get('auto_contrast', False)}, this run has {cfg.data.auto_contrast}")
    if (state["n_input"], state["hidden"]) != (model.n_input, model.n_hidden):
        raise InputError(f"classifier.init = {cfg.classifier.init}: its autoencoder is {state['n_input']} -> "
                         f"{state['hidden']}, this one {model.n_input} -> {model.n_hidden} (data.image_size, "
                         "autoencoder.hidden must be the same)")
    model.load_state_dict(state["state"])


def start_classifier(model, state: dict, classes: list[str], cfg, log=print) -> None:
    """Every weight from `state`; the last layer's only when it names the same classes in the same order (else that
    layer keeps its fresh start: the features carry over, the read-out is learnt anew)."""
    if state["input"] != cfg.classifier.input:
        raise InputError(f"classifier.init = {cfg.classifier.init}: its CNN was trained on {state['input']} images, "
                         f"classifier.input = {cfg.classifier.input}")
    if state.get("auto_contrast", False) != cfg.data.auto_contrast:   # its features read other grey levels
        raise InputError(f"classifier.init = {cfg.classifier.init}: its CNN was trained with data.auto_contrast = "
                         f"{state.get('auto_contrast', False)}, this run has {cfg.data.auto_contrast}")
    own = model.state_dict()
    head = list(own)[-2:]   # the final Linear's weight and bias
    weights = dict(state["state"])
    if list(state["classes"]) != list(classes):
        log(f"classifier.init: its classes {list(state['classes'])} are not {classes}: the last layer starts afresh")
        weights = {k: v for k, v in weights.items() if k not in head}
    wrong = [k for k, v in weights.items() if k not in own or own[k].shape != v.shape]
    if wrong:
        raise InputError(f"classifier.init = {cfg.classifier.init}: its CNN has another shape ({wrong[0]}): "
                         "classifier.width, fc_width and data.image_size must be those it was trained with")
    model.load_state_dict({**own, **weights})


def export(out: str | Path) -> list[Path]:
    """Copy the trained autoencoder and CNN to out/ (autoencoder.pt, classifier.pt), each atomically."""
    out = Path(out)
    sources = {"autoencoder": paths.AE_MODEL, "classifier": paths.CNN_MODEL}
    for src in sources.values():
        if not Path(src).is_file():
            raise InputError(f"{src}: no trained model to export; run the pipeline first (snakemake -j2 evaluate)")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, src in sources.items():
        dest = out / Path(paths.INIT_MODELS[name]).name
        with atomic_path(dest) as tmp:
            shutil.copyfile(src, tmp)
        written.append(dest)
    return written

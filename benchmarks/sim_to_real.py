"""Real photos against the recogniser, through the real DAG (snakemake in one temp copy of the project) and
`roadsense predict`. Parts, each optional:

  sim      the default preset trained on synthetic images only, then `roadsense predict` on --folder:
           accuracy and confusion on all of it and on its two halves (names starting 0-7 / 8-f: the first
           half is the one levers were chosen on, the second was not looked at while choosing)
  few      --few 0,10,50: k real photos per class drawn from --folder added to the synthetic ones
           (data.source = [synthetic, <k photos>]) at each --real-weights (data.real_weight), accuracy on the
           folder's photos not drawn for any k of that split; --splits seeds, mean over them; --few-init synthetic:
           the CNN and autoencoder start from the synthetic-only run's (classifier.init)
  adapt    the synthetic-trained recogniser adapted to --folder without labels (`roadsense predict --adapt
           none|bn|tent|stats`): accuracy, class recall and confusion before and after, on all of it and its
           halves; then each class folder alone, adapted anyway (bn and stats, predict.adapt_max_share=1), and
           whether the guard
           (params.yaml's adapt_max_share) refuses it. After `sim`, or on --models-from's trained models
  head     --few 10,50: k labelled photos per class (the few part's draws) fit `roadsense predict --labelled`'s
           read-out of the synthetic-trained recogniser (vision/head.py); accuracy on the same held-out photos as
           few, beside the CNN's own read-out. After `sim`, or on --models-from's trained models; --splits draws
  curve    --curve 25,50,75: k real photos per class of --folder alone, the autoencoder and CNN from scratch or
           from the synthetic-trained ones (classifier.init: `roadsense export-recogniser` after a synthetic run),
           --inputs decoded,raw; accuracy on the folder's photos no k draws (one split)
  folder   the default preset on --folder alone (data.source = the folder; the pipeline's split of
           originals before augmenting): validation accuracy decoded (paper's input) and raw (ablation)

    python benchmarks/sim_to_real.py                          # sim only, on ../shared/data/pavement-photos-dev
    python benchmarks/sim_to_real.py --parts sim,few,folder --few 0,10,50 --splits 2
    python benchmarks/sim_to_real.py --parts adapt --models-from /tmp/r   # a default-preset run's trained models
    python benchmarks/sim_to_real.py --parts head --few 10,50 --kmax 50 --splits 5 --models-from /tmp/r
    python benchmarks/sim_to_real.py --parts curve --curve 25,50,75 --inputs decoded

Never trains on the photos it reports `sim` accuracy on. Prints one block per part.
"""

import argparse
import json
import random
import shutil
import time
from pathlib import Path

import pandas as pd

from roadsense import paths
from roadsense.sources import class_dirs, image_files
from roadsense.testing import REPO, run, stage_benchmarks, temp_project

DEV = REPO.parent / "shared/data/pavement-photos-dev"


def _smk(project, env, preset, overrides, targets=("evaluate",)):
    since = time.time()
    run(["snakemake", "-j2", *targets, "--config", f"preset={preset}", f"overrides={json.dumps(overrides)}"],
        project, env=env, timeout=10800)
    walls = stage_benchmarks(project, since)
    return sum(s for s, _ in walls.values())


def _predict(project, env, folder: Path, out: str, overrides=()) -> pd.DataFrame:
    run(["roadsense", "predict", "--images", str(folder), "--out", out, *overrides], project, env=env, timeout=3600)
    return pd.read_csv(project / out / "predictions.csv")


def _confusion(frame: pd.DataFrame) -> str:
    return pd.crosstab(frame["true"], frame["predicted"]).to_string()


def _acc(frame: pd.DataFrame) -> float:
    return float((frame["true"] == frame["predicted"]).mean())


def _links(dest: Path, files_by_class: dict[str, list[Path]]) -> Path:
    if dest.is_dir():   # made for an earlier run of the same photos (another real_weight)
        return dest
    for cls, files in files_by_class.items():
        (dest / cls).mkdir(parents=True, exist_ok=True)
        for f in files:
            (dest / cls / f.name).symlink_to(f)
    return dest


def part_sim(project, env, folder, preset):
    wall = _smk(project, env, preset, [])
    syn = json.loads((project / "results/classifier/metrics.json").read_text())
    frame = _predict(project, env, folder, "results/sim2real")
    first = frame["file"].str.split("/").str[-1].str[0].isin(list("01234567"))
    print(f"[sim] trained on synthetic only ({preset} preset, vision stages {wall:.0f} s): synthetic validation "
          f"{syn['input']} {syn['accuracy']:.4f}")
    print(f"[sim] real photos {folder}: accuracy {_acc(frame):.4f} on {len(frame)} "
          f"(tuning half 0-7: {_acc(frame[first]):.4f} on {first.sum()}, held-out half 8-f: "
          f"{_acc(frame[~first]):.4f} on {(~first).sum()})")
    print(_confusion(frame), flush=True)


def _recall(frame: pd.DataFrame) -> str:
    return ", ".join(f"{c} {((g['predicted'] == c).mean()):.2f}" for c, g in frame.groupby("true"))


def part_adapt(project, env, folder, tmp):
    for method in ("none", "bn", "tent", "stats"):
        frame = _predict(project, env, folder, f"results/adapt-{method}", ["--adapt", method])
        first = frame["file"].str.split("/").str[-1].str[0].isin(list("01234567"))
        print(f"[adapt] --adapt {method}: accuracy {_acc(frame):.4f} on {len(frame)} (half 0-7: {_acc(frame[first]):.4f}, "
              f"half 8-f: {_acc(frame[~first]):.4f}); recall {_recall(frame)}")
        print(_confusion(frame), flush=True)
    for d in class_dirs(folder):
        one = _links(tmp / f"one-{d.name}", {d.name: image_files(d)})
        scores = {}
        for method in ("bn", "stats"):
            frame = _predict(project, env, one, f"results/one-{d.name}-{method}",
                             ["--adapt", method, "predict.adapt_max_share=1.0"])
            m = json.loads((project / f"results/one-{d.name}-{method}/metrics.json").read_text())
            scores |= {"unadapted": m["before_adapt"]["accuracy"], method: m["accuracy"]}
        guard = run(["roadsense", "predict", "--images", str(one), "--out", f"results/guard-{d.name}", "--adapt", "bn"],
                    project, env=env, check=False, timeout=3600)
        print(f"[adapt] {d.name} alone ({len(frame)} photos): " + ", ".join(f"{k} {v:.4f}" for k, v in scores.items())
              + f"; the guard {'refuses it' if guard.returncode == 2 else 'lets it through'}", flush=True)


def permutations(per_class: dict, splits: int) -> list[dict]:
    """Per split, each class's photos in that split's seeded order (the few and head parts, and head_variants.py,
    draw the first k of them)."""
    return [{c: random.Random(split).sample(files, len(files)) for c, files in per_class.items()}
            for split in range(splits)]


def _draws(folder, splits, kmax, tmp):
    """Per split a permutation of each class's photos, and a folder of the photos after its first `kmax` (the
    first kmax photos of each class's permutation are drawn from, never scored)."""
    drawn = permutations({d.name: image_files(d) for d in class_dirs(folder)}, splits)
    held = [_links(tmp / f"held-{split}-{kmax}", {c: f[kmax:] for c, f in d.items()}) for split, d in enumerate(drawn)]
    return drawn, held


def part_head(project, env, folder, ks, splits, tmp, kmax=None):
    """k labelled photos per class (the few part's draws) fit `roadsense predict --labelled`'s read-out of the
    trained recogniser; scored on the same held-out photos, beside the CNN's own read-out."""
    kmax = kmax or max(ks)
    if max(ks) > kmax:
        raise SystemExit(f"head: --few {max(ks)} is more than --kmax {kmax}: the labelled photos would be scored")
    drawn, held = _draws(folder, splits, kmax, tmp)
    for k in ks:
        accs, own, eces, raw = [], [], [], []
        for split in range(splits):
            labelled = _links(tmp / f"few-{split}-{k}", {c: f[:k] for c, f in drawn[split].items()})
            out = f"results/head-{split}-{k}"
            frame = _predict(project, env, held[split], out, ["--labelled", str(labelled)])
            m = json.loads((project / out / "metrics.json").read_text())
            accs.append(_acc(frame))
            own.append(m["before_head"]["accuracy"])
            eces.append(m["ece"])
            raw.append(m["head"]["ece_uncalibrated"])
            print(f"[head] split {split}, {k:3d} labelled photos per class: accuracy {accs[-1]:.4f} on {len(frame)} "
                  f"held-out photos (block {m['head']['block']}, C {m['head']['c']:g}, cross-validated "
                  f"{m['head']['cv_accuracy']:.3f}, temperature {m['head']['temperature']:.2f}, ECE {raw[-1]:.3f} -> "
                  f"{eces[-1]:.3f}); "
                  f"the CNN's own read-out {own[-1]:.4f}; recall {_recall(frame)}", flush=True)
        print(f"[head] {k:3d} per class: mean accuracy {sum(accs) / splits:.4f} over {splits} split(s) (range "
              f"{min(accs):.4f}-{max(accs):.4f}); ECE {sum(raw) / splits:.3f} at T = 1, {sum(eces) / splits:.3f} at the "
              f"head's temperature (range {min(eces):.3f}-{max(eces):.3f}); "
              f"the CNN's own {sum(own) / splits:.4f}", flush=True)


def part_few(project, env, folder, preset, ks, splits, tmp, weights=(1.0,), kmax=None, inits=("scratch",)):
    """inits: "scratch" and/or "synthetic" (the CNN and autoencoder start from the k = 0 run's, classifier.init)."""
    if "synthetic" in inits and 0 not in ks:
        ks = [0, *ks]   # the synthetic-only run is the start
    kmax = kmax or max(ks)
    drawn, held = _draws(folder, splits, kmax, tmp)
    runs = [(0, 1.0, "scratch")] * (0 in ks) + [(k, w, i) for k in sorted(ks) if k for w in weights for i in inits]
    results = {run: [] for run in runs}
    start = tmp / "few-synthetic"
    for k, w, init in runs:   # k = 0: the synthetic-only model, trained once and scored on every split's held-out photos
        for split in range(splits) if k else [None]:
            overrides = [] if k == 0 else [
                f"data.source=[synthetic,{_links(tmp / f'few-{split}-{k}', {c: f[:k] for c, f in drawn[split].items()})}]",
                f"data.real_weight={w}", f"classifier.init={start if init == 'synthetic' else 'null'}"]
            wall = _smk(project, env, preset, overrides)
            if k == 0 and "synthetic" in inits:
                run(["roadsense", "export-recogniser", "--out", str(start)], project, env=env)
            for s in range(splits) if k == 0 else [split]:
                acc = _acc(_predict(project, env, held[s], f"results/few-{s}-{k}-{w}-{init}"))
                results[(k, w, init)].append(acc)
                print(f"[few] split {s}, {k:3d} real photos per class added, real_weight {w:g}, from {init}: accuracy "
                      f"{acc:.4f} on {sum(len(f) - kmax for f in drawn[s].values())} held-out photos ({wall:.0f} s of "
                      "stages)", flush=True)
    for (k, w, init), accs in results.items():
        print(f"[few] {k:3d} per class, real_weight {w:g}, from {init}: mean accuracy {sum(accs) / len(accs):.4f} over "
              f"{len(accs)} split(s) ({', '.join(f'{a:.4f}' for a in accs)})", flush=True)


def part_curve(project, env, folder, preset, ks, inputs, tmp, split=0):
    """k real photos per class alone (data.source = those photos), the CNN (and the autoencoder) from scratch or
    from the synthetic-trained recogniser (classifier.init), scored on the photos no k draws (one split)."""
    classes = {d.name: image_files(d) for d in class_dirs(folder)}
    drawn = {c: random.Random(split).sample(files, len(files)) for c, files in classes.items()}
    kmax = max(ks)
    held = _links(tmp / f"curve-held-{split}", {c: f[kmax:] for c, f in drawn.items()})
    n_held = sum(len(f) - kmax for f in drawn.values())
    for inp in inputs:
        wall = _smk(project, env, preset, [f"classifier.input={inp}"])
        start = tmp / f"synthetic-{inp}"
        run(["roadsense", "export-recogniser", "--out", str(start)], project, env=env)
        acc = _acc(_predict(project, env, held, f"results/curve-{inp}-synthetic",
                            [f"preset={preset}", f"classifier.input={inp}"]))
        print(f"[curve] {inp}: synthetic only {acc:.4f} on {n_held} held-out photos ({wall:.0f} s of stages)", flush=True)
        for k in ks:
            photos = _links(tmp / f"curve-{split}-{k}", {c: f[:k] for c, f in drawn.items()})
            for init in ("null", str(start)):
                over = [f"data.source={photos}", f"classifier.input={inp}", f"classifier.init={init}"]
                wall = _smk(project, env, preset, over)
                started = "AE init: the weights of classifier.init" in (project / "results/logs/autoencoder.log").read_text()
                assert started == (init != "null"), "the autoencoder did not start as classifier.init says"
                acc = _acc(_predict(project, env, held, f"results/curve-{inp}-{k}-{len(init)}",
                                    [f"preset={preset}", *over]))
                print(f"[curve] {inp}, {k:3d} real photos per class, {'from scratch' if init == 'null' else 'from synthetic'}: "
                      f"accuracy {acc:.4f} on {n_held} held-out photos ({wall:.0f} s of stages)", flush=True)


def part_folder(project, env, folder, preset):
    wall = _smk(project, env, preset, [f"data.source={folder}"], targets=("evaluate", "ablation"))
    abl = json.loads((project / "results/ablation/metrics.json").read_text())
    meta = json.loads((project / "data/originals/meta.json").read_text())
    print(f"[folder] {folder} alone ({len(meta['train'])} train / {len(meta['val'])} validation originals): "
          f"validation accuracy decoded {abl['decoded']['accuracy']:.4f}, raw {abl['raw']['accuracy']:.4f} "
          f"({wall:.0f} s of stages)")
    print(pd.read_csv(project / "results/classifier/confusion.csv").to_string(index=False), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--folder", type=Path, default=DEV, help="photo folder <class>/<photo> (default: %(default)s)")
    ap.add_argument("--parts", default="sim", help="comma-separated: sim, adapt, head, few, curve, folder")
    ap.add_argument("--few", default="0,10,50", help="real photos per class added, for the few part")
    ap.add_argument("--splits", type=int, default=2, help="random draws of the few part's photos")
    ap.add_argument("--real-weights", default="1", help="few: data.real_weight values, comma-separated")
    ap.add_argument("--few-init", default="scratch", help="few: scratch and/or synthetic (classifier.init: the "
                                                           "synthetic-only run's models), comma-separated")
    ap.add_argument("--kmax", type=int, help="few: photos per class held out of scoring (default: the largest of "
                                             "--few; give the same value to compare runs with different --few)")
    ap.add_argument("--curve", default="25,50,75", help="curve: real photos per class")
    ap.add_argument("--inputs", default="decoded,raw", help="curve: classifier.input values")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    ap.add_argument("--models-from", type=Path, help="adapt, head: a project whose trained models (GA results, originals) to use "
                                                     "instead of training (sim)")
    args = ap.parse_args()
    folder = args.folder.resolve()
    if not folder.is_dir():
        raise SystemExit(f"{folder}: no photo folder (pass --folder)")
    parts = args.parts.split(",")
    with temp_project("roadsense-sim2real-", args.keep) as (project, env):
        if "sim" in parts:
            part_sim(project, env, folder, args.preset)
        if {"adapt", "head"} & set(parts):
            if args.models_from:
                ga = (args.models_from / paths.GA_RESULT).parent
                for rel in (paths.AE_MODEL, paths.CNN_MODEL,
                            *sorted(str(p.relative_to(args.models_from)) for p in ga.glob("*.json"))):
                    (project / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(args.models_from / rel, project / rel)
                if "adapt" in parts:   # --adapt stats fits on the originals
                    shutil.copytree(args.models_from / paths.ORIGINALS, project / paths.ORIGINALS, dirs_exist_ok=True)
            elif "sim" not in parts:
                raise SystemExit("adapt, head: run them after sim (--parts sim,adapt) or pass --models-from")
        if "adapt" in parts:
            part_adapt(project, env, folder, project.parent)
        if "head" in parts:
            part_head(project, env, folder, [int(k) for k in args.few.split(",") if int(k)], args.splits,
                      project.parent, args.kmax)
        if "few" in parts:
            part_few(project, env, folder, args.preset, [int(k) for k in args.few.split(",")], args.splits,
                     project.parent, [float(w) for w in args.real_weights.split(",")], args.kmax,
                     args.few_init.split(","))
        if "curve" in parts:
            part_curve(project, env, folder, args.preset, [int(k) for k in args.curve.split(",")],
                       args.inputs.split(","), project.parent)
        if "folder" in parts:
            part_folder(project, env, folder, args.preset)


if __name__ == "__main__":
    main()

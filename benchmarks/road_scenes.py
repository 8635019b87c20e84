"""The recogniser on a car's forward view: generator scenes (vision/scene.py) it never trained on, written as a photo
folder at a dashcam-like size and read by `roadsense predict`, through the real DAG (snakemake in a temp copy).

  flat    the preset as it is (top-down surface photos), the scenes read with data.crop = center (the whole frame's
          centred square) and = road (the lane ahead, rectified)
  scene   trained on the generator's scenes through their road crop (data.scene = true, data.crop = road), the
          scenes read with data.crop = road; with --folder, that model on surface photos too (centred square)

    python benchmarks/road_scenes.py                          # both parts, 100 scenes per class at 480 x 640
    python benchmarks/road_scenes.py --parts scene --folder ../shared/data/pavement-photos-dev

The scored scenes' seeds (--seed) are never a training image's: training images are drawn from data.seed. Each
accuracy is given over the four roads and over three (asphalt, cement, gravel: the surfaces road-scene datasets
label; the prediction is still one of four). Prints one line per reading, and the confusion.
"""

import argparse
import sys
from pathlib import Path

import cv2

sys.path.insert(0, str(Path(__file__).parent))
from sim_to_real import _acc, _confusion, _predict, _recall, _smk  # noqa: E402

from roadsense.testing import temp_project  # noqa: E402
from roadsense.vision import scene, synth  # noqa: E402

THREE = ("asphalt", "cement", "gravel")


def write_scenes(root: Path, per_class: int, size: int, seed: int) -> Path:
    for c, road in enumerate(synth.ROAD_TYPES):
        (root / road).mkdir(parents=True, exist_ok=True)
        for k in range(per_class):
            img = scene.generate_scene(road, size, synth.image_seed(seed, c, k))
            assert cv2.imwrite(str(root / road / f"{k:04d}.png"), img[..., ::-1])
    return root


def report(tag: str, frame) -> None:
    three = frame[frame["true"].isin(THREE)]
    print(f"[{tag}] accuracy {_acc(frame):.4f} on {len(frame)} (four roads), {_acc(three):.4f} on {len(three)} "
          f"(asphalt, cement, gravel); recall {_recall(frame)}")
    print(_confusion(frame), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", default="flat,scene", help="comma-separated: flat, scene")
    ap.add_argument("--per-class", type=int, default=100, help="scenes per road (default: %(default)s)")
    ap.add_argument("--size", type=int, default=160, help="scene = 3 x 4 times this, px (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=424242, help="the scored scenes' seed (default: %(default)s)")
    ap.add_argument("--folder", type=Path, help="scene: also score that model on this folder of surface photos")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    args = ap.parse_args()
    parts = args.parts.split(",")
    preset = [f"preset={args.preset}"]
    with temp_project("roadsense-scenes-", args.keep) as (project, env):
        scenes = write_scenes(project.parent / "scenes", args.per_class, args.size, args.seed)
        print(f"{args.per_class} scenes per road, {3 * args.size} x {4 * args.size} px, seed {args.seed}: {scenes}")
        if "flat" in parts:
            wall = _smk(project, env, args.preset, [])
            print(f"[flat] trained on surface photos ({args.preset} preset, vision stages {wall:.0f} s)")
            for crop in ("center", "road"):
                report(f"flat, crop {crop}", _predict(project, env, scenes, f"results/flat-{crop}", [*preset, f"data.crop={crop}"]))
        if "scene" in parts:
            over = ["data.scene=true", "data.crop=road"]
            wall = _smk(project, env, args.preset, over)
            print(f"[scene] trained on scene crops ({args.preset} preset, vision stages {wall:.0f} s)")
            report("scene, crop road", _predict(project, env, scenes, "results/scene-road", [*preset, *over]))
            if args.folder:
                report(f"scene, surface photos {args.folder.name}",
                       _predict(project, env, args.folder.resolve(), "results/scene-folder", [*preset, "data.scene=true"]))


if __name__ == "__main__":
    main()

"""Recognition accuracy against vision params: the real vision DAG (images -> evaluate, plus the
ablation's raw-input CNN with --raw) in one temp copy of the project, once per point; between points
Snakemake reruns only the stages whose params changed. Each point is a comma-separated list of
Hydra overrides (an empty string = the preset as is). Run from the repo root with the venv active:

    python benchmarks/recognition_sweep.py --raw "" "data.originals_per_class=300"
    python benchmarks/recognition_sweep.py "autoencoder.hidden=1024" "autoencoder.hidden=4096"
    python benchmarks/recognition_sweep.py --raw "classifier.precision=fp32,autoencoder.precision=fp32" \
        "classifier.precision=bf16,autoencoder.precision=bf16"        # bf16 against fp32 accuracy

Prints, per point: autoencoder val PSNR, validation accuracy (decoded / raw), and the wall time of
each stage that ran for it (Snakemake benchmark files).
"""

import argparse
import json
import time

from roadsense.testing import run, stage_benchmarks, temp_project


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("points", nargs="+", help='comma-separated overrides per point, e.g. "data.seed=1,augment.seed=2"')
    ap.add_argument("--preset", default="default")
    ap.add_argument("--raw", action="store_true", help="also train the CNN on raw images (the ablation stage)")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    args = ap.parse_args()
    targets = ["evaluate"] + (["ablation"] if args.raw else [])
    with temp_project("roadsense-sweep-", args.keep) as (project, env):
        for point in args.points:
            overrides = [o.strip() for o in point.split(",") if o.strip()]
            since = time.time()
            run(["snakemake", "-j2", *targets, "--config", f"preset={args.preset}", f"overrides={json.dumps(overrides)}"],
                project, env=env, timeout=7200)
            res = project / "results"
            ae = json.loads((res / "vision/autoencoder/metrics.json").read_text())
            acc = json.loads((res / "classifier/metrics.json").read_text())
            line = (f"[{point or 'preset as is'}] AE val PSNR {ae['val_psnr_db']:.2f} dB, "
                    f"accuracy {acc['input']} {acc['accuracy']:.4f}")
            if "precision" in acc:   # what classifier.precision resolved to
                line += f" ({acc['precision']})"
            if args.raw:
                abl = json.loads((res / "ablation/metrics.json").read_text())
                other = "raw" if acc["input"] == "decoded" else "decoded"
                line += f", {other} {abl[other]['accuracy']:.4f}"
            walls = sorted(stage_benchmarks(project, since).items(), key=lambda kv: -kv[1][0])
            print(line)
            print("    stages run: " + ", ".join(f"{k} {s:.0f} s" for k, (s, _) in walls), flush=True)


if __name__ == "__main__":
    main()

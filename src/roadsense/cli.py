"""`roadsense <stage> [--road NAME] [hydra overrides...]`: argument parsing only."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

from .io import InputError, one_line


def _stages():
    from . import dag

    return dag.STAGES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="roadsense", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for stage in _stages().values():
        p = sub.add_parser(stage.name, help=stage.help)
        if stage.per_road:
            p.add_argument("--road", required=True, help="road name (a key of `roads` in params.yaml)")
        if stage.name == "predict":
            p.add_argument("--images", help="folder of photos, flat or <class>/ folders (default: predict.images)")
            p.add_argument("--out", help="output folder (default: results/predict)")
            p.add_argument("--adapt", choices=["none", "bn", "tent", "stats"],
                           help="adapt to the photos without labels first: bn / tent the CNN's BatchNorm layers, stats "
                                "a read-out of its texture statistics (default: predict.adapt)")
            p.add_argument("--labelled", help="<class>/ folders of a few labelled photos of the same camera: a "
                                              "read-out fitted on them replaces the CNN's (default: predict.labelled)")
            p.add_argument("--readout", help="a read-out an earlier run fitted (its head.json or readout_adapted.json), "
                                             "applied as it is to these photos of the same camera")
        p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. preset=tiny ga.population=50")
    p = sub.add_parser("dvc-yaml", help="write dvc.yaml from the stage registry")
    p.add_argument("--check", action="store_true", help="exit 1 if dvc.yaml is not current")
    p = sub.add_parser("smk-rules", help="write workflow/rules/stages.smk (the Snakemake rules) from the stage registry")
    p.add_argument("--check", action="store_true", help="exit 1 if the rules file is not current")
    p = sub.add_parser("config-schema", help="write workflow/schemas/config.schema.yaml from the config model")
    p.add_argument("--check", action="store_true", help="exit 1 if the schema is not current")
    p = sub.add_parser("predict-response", help="the trained response recogniser on measured car signals (--signals) "
                                                "or a road profile driven through the car (--profile, --speed)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--signals", help="CSV: time_s, body_accel_m_s2[, wheel_accel_m_s2, deflection_m], speed_m_s")
    src.add_argument("--profile", help="road profile CSV (distance_m, elevation_m), driven through the quarter car")
    p.add_argument("--speed", type=float, help="--profile: the speed it is driven at [m/s]")
    p.add_argument("--current", type=float, default=0.0, help="--profile: the damper current [A] (default 0)")
    p.add_argument("--out", required=True, help="output folder: predictions.csv, predictions.png")
    p.add_argument("--model", default="results/response/model.pt", help="the recogniser (default: the DAG's)")
    p.add_argument("overrides", nargs="*", help="Hydra overrides (the car and sensors of --profile)")
    p = sub.add_parser("export-recogniser", help="copy the trained autoencoder and CNN to a folder classifier.init "
                                                 "can start another run from (sim-to-real fine-tuning)")
    p.add_argument("--out", required=True, help="folder: autoencoder.pt, classifier.pt")
    sub.add_parser("docs-results", help="write docs/results.md from the reports of a default-preset run")
    sub.add_parser("init-tracking", help="create the MLflow store and experiment (before parallel jobs)")
    p = sub.add_parser("tracking", help="sync: write the MLflow runs spooled while the store was unavailable; "
                                        "url: the MLflow UI's page of the runs")
    p.add_argument("action", choices=["sync", "url"])
    p.add_argument("--base", default="http://127.0.0.1:5000", help="url: where `mlflow ui` / `mlflow server` listens")
    p = sub.add_parser("config", help="print the composed, validated config (--out: write it to results/config.yaml, "
                                      "DVC's params file)")
    p.add_argument("--out", choices=["results/config.yaml"], help="write it there instead (the dvc.yaml stage `config`)")
    p.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _run(args)
    except InputError as exc:
        print(f"roadsense {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        print(f"roadsense {args.command}: stopped by SIGTERM (unfinished outputs removed)", file=sys.stderr)
        return 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM (scancel, a SLURM time limit, a job killed by snakemake or dvc), raised where the stage is,
    so it unwinds like Ctrl-C: atomic writes remove their temps and the last checkpoint stays. Left at
    the default action, SIGTERM ends the process on the spot and leaves every temp behind."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _run(args) -> int:
    if args.command == "dvc-yaml":
        from . import dag

        return dag.write_dvc_yaml(check=args.check)
    if args.command == "smk-rules":
        from . import smk_rules

        return smk_rules.write(check=args.check)
    if args.command == "config-schema":
        from . import config

        return config.write_schema(check=args.check)
    if args.command == "export-recogniser":
        from .vision import pretrained

        for path in pretrained.export(args.out):
            print(f"wrote {path}")
        return 0
    if args.command == "docs-results":
        from .report import results_doc

        return results_doc.write()
    if args.command == "init-tracking":
        from . import tracking

        tracking.init_store()
        return 0
    if args.command == "tracking":
        from . import tracking

        if args.action == "url":
            print(tracking.ui_url(args.base))
            return 0
        try:
            written = tracking.sync()
        except Exception as exc:  # the store is still unavailable: say so in one line
            print(f"roadsense tracking sync: error: {one_line(exc, 300)}", file=sys.stderr)
            return 1
        print(f"roadsense tracking sync: {written} spooled record(s) written to {tracking.tracking_uri()}")
        return 0
    if args.command == "predict-response":
        from . import config
        from .stages import predict_response

        predict_response.run(config.load(args.overrides), args.signals, args.profile, args.speed, args.current,
                             args.out, args.model)
        return 0
    return _run_stage(args)


def _run_stage(args) -> int:
    """A stage (or `config`): config, threads, the stage, its params file."""
    from . import config, threads

    cfg = config.load(args.overrides)   # loads no numpy/numba/torch: the pools are sized before they load
    if args.command != "config":
        threads.pin(threads.count(_stages()[args.command].thread_count(cfg)))
    if os.environ.get("DVC_STAGE"):
        _check_dvc_yaml(cfg)
        config.check_not_shadowed(cfg.preset)
    from . import dag

    if args.command == "config":
        if args.out:
            print(f"{dag.write_config(cfg)}: the composed config (preset {cfg.preset})")
        else:
            print(dag.config_yaml(cfg), end="")
        return 0

    stage = _stages()[args.command]
    if stage.per_road:
        cfg.road(args.road)  # unknown road: one-line error before any work
    _remove_stale_temps(stage, cfg, getattr(args, "road", None))
    started = time.time()
    if stage.name == "predict":
        stage.run(cfg, args.images, args.out, args.adapt, args.labelled, args.readout)
    elif stage.per_road:
        stage.run(cfg, args.road)
    else:
        stage.run(cfg)
    # the params the outputs were made from, dated before them (so Snakemake takes a DVC run's outputs as current)
    road = args.road if stage.per_road else None
    dag.refresh_params(cfg, stage, road, mtime=started)
    if os.environ.get("DVC_STAGE"):
        dag.drop_benchmark(stage, road)
    print(threads.report())
    print(threads.cpu_report())
    return 0


def _remove_stale_temps(stage, cfg, road) -> None:
    """A run killed with SIGKILL (or the machine going down) leaves its temps: remove those of this
    stage's outputs before it starts, as only this stage writes them."""
    from .io import remove_stale_temps

    for out in stage.out_paths(list(cfg.roads), road):
        for tmp in remove_stale_temps(out):
            print(f"removed {tmp}: left by a killed run")


def _check_dvc_yaml(cfg) -> None:
    """Under `dvc repro`, refuse to run from a dvc.yaml that no longer matches params.yaml: its deps would
    miss a new photo folder or road CSV, and DVC would not notice when they change."""
    from . import dag

    if not dag.dvc_yaml_current(cfg):
        raise InputError("dvc.yaml does not match params.yaml (data.source, predict.images, roads or a road's csv "
                         "changed): run `roadsense dvc-yaml`, then `dvc repro` again")


if __name__ == "__main__":
    sys.exit(main())

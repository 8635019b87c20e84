# roadsense: the whole study as one DAG. `snakemake -j2` runs the default preset;
# `snakemake -j2 --config preset=tiny` (or paper) picks a preset;
# `snakemake -j2 --config 'overrides=["ga.population=100"]'` overrides any param (Hydra syntax).
# Rules take inputs/outputs/params/commands from the stage registry (src/roadsense/dag.py),
# the same registry dvc.yaml is generated from.
import os
import time
import uuid

from roadsense import config as rs_config
from roadsense import dag as rs_dag
from roadsense import dvc_state as rs_dvc_state
from roadsense import manifest as rs_manifest
from roadsense import tracking as rs_tracking


configfile: "params.yaml"


# --config may only pick a preset or pass overrides: a nested key there would silently replace a
# whole section, so it is refused.
_extra = {k for k in config if k not in ("preset", "overrides")} - set(rs_config.load().model_dump())
if _extra:
    raise ValueError(f"--config {', '.join(sorted(_extra))}: unknown; use --config preset=NAME or "
                     "--config 'overrides=[\"key=value\"]'")
OVERRIDES = [f"preset={config.get('preset', 'default')}"] + list(config.get("overrides", []))
CFG = rs_config.load(OVERRIDES)
# photo folders: a manifest per folder (rewritten only when a photo is added, replaced or deleted) is what
# the stages reading it depend on, since the folder's own mtime does not change (roadsense/manifest.py)
for _folder in rs_dag.photo_folders(CFG):
    rs_manifest.refresh(_folder)
R = rs_dag.SnakemakeView(CFG, OVERRIDES)
# one MLflow parent run per snakemake invocation
os.environ.setdefault("ROADSENSE_PIPELINE_RUN", f"smk-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}")


wildcard_constraints:
    road="|".join(CFG.roads),


# the MLflow parent run: created before any job from the full config, ended with the pipeline
onstart:
    rs_tracking.pipeline_start(CFG)


# Snakemake keeps only the last onsuccess block: one block does both.
# The run's outputs go into dvc.lock and the DVC cache, so `dvc status` is clean after it (dvc_state.py),
# then the MLflow parent run ends FINISHED with the headline metrics.
onsuccess:
    rs_dvc_state.record(CFG, [(j.rule.name, dict(j.wildcards)) for j in workflow.dag.jobs])
    rs_tracking.pipeline_end(CFG, "FINISHED")


onerror:
    rs_tracking.pipeline_end(CFG, "FAILED")


rule all:
    input:
        R.targets(),
    default_target: True


include: "workflow/rules/stages.smk"

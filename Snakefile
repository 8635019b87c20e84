# roadsense: the whole study as one DAG. `snakemake -j2` runs the default preset;
# `snakemake -j2 --config preset=tiny` (or paper) picks a preset;
# `snakemake -j2 --config 'overrides=["ga.population=100"]'` overrides any param (Hydra syntax).
# The rules (workflow/rules/stages.smk) are generated from the stage registry (src/roadsense/dag.py,
# `roadsense smk-rules`), the same registry dvc.yaml is generated from.
import os
import sys
import time
import uuid

from snakemake.utils import min_version, validate

from roadsense import config as rs_config
from roadsense import dag as rs_dag
from roadsense import dvc_state as rs_dvc_state
from roadsense import manifest as rs_manifest
from roadsense import tracking as rs_tracking
from roadsense.io import InputError

min_version("9.27")  # the version requirements.lock pins, the only one tested


configfile: "params.yaml"


report: "workflow/report/workflow.rst"


# Params come from params.yaml, a preset and Hydra overrides only: --configfile, or --config on any key
# but preset/overrides, would merge into Snakemake's `config`, which no stage reads, and be silently
# ignored. Refused in one line (sys.exit prints just the message).
try:
    OVERRIDES = rs_dag.snakemake_overrides(dict(workflow.config_settings.config), workflow.overwrite_configfiles,
                                           config.get("preset", "default"))
    CFG = rs_config.load(OVERRIDES)
except InputError as exc:
    sys.exit(f"roadsense: {exc}")
# the same model as a JSON schema, the Snakemake way (load() above already gave any error in one line)
validate(config, "workflow/schemas/config.schema.yaml", set_default=False)
# the composed config (preset and overrides applied) is what the report's captions quote (snakemake.config)
config.update(CFG.model_dump(mode="json"))
# photo folders: a manifest per folder (rewritten only when a photo is added, replaced or deleted) is what
# the stages reading it depend on, since the folder's own mtime does not change (roadsense/manifest.py)
for _folder in rs_dag.photo_folders(CFG):
    rs_manifest.refresh(_folder)
R = rs_dag.SnakemakeView(CFG, OVERRIDES)
# one MLflow parent run per snakemake invocation (a group of its jobs' runs, started now)
os.environ.setdefault("ROADSENSE_PIPELINE_RUN", f"smk-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}")
os.environ.setdefault("ROADSENSE_PIPELINE_START_MS", str(int(time.time() * 1000)))


# the MLflow parent run is made from this invocation's composed config (its jobs each load only their overrides)
onstart:
    rs_tracking.pipeline_config(CFG)


wildcard_constraints:
    road="|".join(CFG.roads),


# the run's outputs go into dvc.lock and the DVC cache, so `dvc status` is clean after it (dvc_state.py), and
# every job's MLflow run is written before snakemake returns (each a warning, never a failure)
onsuccess:
    rs_dvc_state.record(CFG, [(j.rule.name, dict(j.wildcards)) for j in workflow.dag.jobs],
                        rs_dvc_state.granted_threads(workflow.dag.jobs))
    rs_tracking.flush()


onerror:
    rs_tracking.flush()


rule all:
    input:
        R.targets(),
    default_target: True


include: "workflow/rules/stages.smk"

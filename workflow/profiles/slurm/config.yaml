# Cluster runs through the Snakemake SLURM executor plugin (snakemake-executor-plugin-slurm, pinned in
# requirements.lock). Every rule already declares threads (1, or the param stage_threads), mem_mb and
# runtime (src/roadsense/dag.py); the stages that run the autoencoder or the CNN take their device from
# classifier.device (auto: CUDA when the job sees one) and ask for one GPU here. Use:
#
#   snakemake --profile workflow/profiles/slurm --config preset=paper
#
# Edit the partition names to your site's. `make test-cluster` runs this profile, unchanged, on a
# single-node SLURM started on this machine (workflow/scripts/local-slurm.sh; tests/e2e/test_cluster.py).
executor: slurm
jobs: 50                              # jobs in the queue at once
latency-wait: 60                      # shared filesystems are slow to show new files
rerun-incomplete: true
show-failed-logs: true
printshellcmds: true
# No slurm_account: the plugin then guesses it from your last jobs (sacct) or submits without one, as a
# cluster without accounting needs. Set `slurm_account: NAME` under default-resources to pick one
# (`sacctmgr show assoc user=$USER` lists yours). Without accounting (no sacct) also pass
# `--slurm-status-command squeue` (needs MinJobAge >= 3 x --slurm-init-seconds-before-status-checks).
default-resources:
  slurm_partition: "cpu"
  mem_mb: 4000
  runtime: 60                         # minutes
# GPUs go through the plugin's `gpu` resource (sbatch --gpus=N); the plugin refuses --gres/--gpus in
# slurm_extra. Use `gres: "gpu:a100:1"` instead of `gpu` to ask for a GPU type by GRES name.
set-resources:
  autoencoder:
    slurm_partition: "gpu"
    gpu: 1
  decode:
    slurm_partition: "gpu"
    gpu: 1
  classifier:
    slurm_partition: "gpu"
    gpu: 1
  evaluate:
    slurm_partition: "gpu"
    gpu: 1
  ablation:
    slurm_partition: "gpu"
    gpu: 1
  control:
    slurm_partition: "gpu"
    gpu: 1
  camera:
    slurm_partition: "gpu"
    gpu: 1
  predict:
    slurm_partition: "gpu"
    gpu: 1

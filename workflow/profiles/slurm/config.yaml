# Cluster runs through the Snakemake SLURM executor plugin (installed with the project:
# snakemake-executor-plugin-slurm). Every rule already declares threads, mem_mb and runtime, and
# the GPU-worthy stages (autoencoder, decode, classifier, evaluate) take their device from
# classifier.device, so no rule needs editing. Use:
#
#   snakemake --profile workflow/profiles/slurm --config preset=paper
#
# Adjust the account/partition lines to your site. Not exercised here (no SLURM on this machine).
executor: slurm
jobs: 50                              # jobs in the queue at once
latency-wait: 60                      # shared filesystems are slow to show new files
rerun-incomplete: true
show-failed-logs: true
default-resources:
  slurm_account: "your_account"       # sacctmgr show assoc user=$USER
  slurm_partition: "cpu"
  mem_mb: 4000
  runtime: 60                         # minutes
set-resources:
  classifier:
    slurm_partition: "gpu"
    slurm_extra: "'--gres=gpu:1'"
  autoencoder:
    slurm_partition: "gpu"
    slurm_extra: "'--gres=gpu:1'"

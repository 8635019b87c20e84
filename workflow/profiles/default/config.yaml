# Local runs. Snakemake 8+ picks this workflow profile up automatically
# (`snakemake -j2` reads it; `--workflow-profile none` ignores it).
rerun-incomplete: true     # a job killed mid-run (Ctrl-C) is redone, never taken as complete
show-failed-logs: true     # print a failing stage's one-line error instead of only the log path
printshellcmds: true
default-resources:
  mem_mb: 1000
  runtime: 10

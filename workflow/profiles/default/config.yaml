# Local runs: `snakemake -j2 --workflow-profile workflow/profiles/default` (what `make reproduce` runs).
# Snakemake only auto-loads a workflow profile from profiles/ next to the Snakefile, so name it.
rerun-incomplete: true     # a job killed mid-run (Ctrl-C) is redone, never taken as complete
show-failed-logs: true     # print a failing stage's one-line error instead of only the log path
printshellcmds: true
default-resources:
  mem_mb: 1000
  runtime: 10

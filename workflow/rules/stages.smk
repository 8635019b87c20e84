# One rule per stage of the registry (src/roadsense/dag.py): suspension (paper sections 2, 4.2),
# vision (3, 4.1), the closed loop (Fig. 8) and the reproduction report. Inputs, outputs, params,
# command, log, benchmark, threads and resources all come from the registry, so the rules and
# dvc.yaml cannot drift apart. The command is a param (R.command), not part of the shell string:
# a shell string built from the loop variable would be formatted at run time, after the loop has
# moved on, and every rule would run the last stage's command. The config a stage reads is an input
# file (dag.refresh_params), not a param, so that a stage run by DVC is not rerun by Snakemake.

for _name in rs_dag.active_stages(CFG):

    rule:
        name:
            _name
        input:
            R.inputs(_name),
        output:
            R.outputs(_name),
        params:
            cmd=R.command(_name),
            overrides=R.stage_overrides(_name),
        log:
            R.log(_name),
        benchmark:
            R.benchmark(_name)
        threads: rs_dag.STAGES[_name].thread_count(CFG)
        conda:
            "../envs/roadsense.yaml"
        resources:
            mem_mb=rs_dag.STAGES[_name].mem_mb,
            runtime=rs_dag.STAGES[_name].runtime_min,
        shell:
            "ROADSENSE_THREADS={threads} {params.cmd} {params.overrides} > {log} 2>&1"

# Suspension half (paper sections 2 and 4.2). Everything comes from the stage registry.


rule road:
    input:
        R.inputs("road"),
    output:
        R.outputs("road"),
    params:
        cfg=R.params("road"),
        overrides=R.stage_overrides("road"),
    log:
        R.log("road"),
    benchmark:
        R.benchmark("road")
    threads: rs_dag.STAGES["road"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["road"].mem_mb,
        runtime=rs_dag.STAGES["road"].runtime_min,
    shell:
        R.shell("road")


rule damper:
    input:
        R.inputs("damper"),
    output:
        R.outputs("damper"),
    params:
        cfg=R.params("damper"),
        overrides=R.stage_overrides("damper"),
    log:
        R.log("damper"),
    benchmark:
        R.benchmark("damper")
    threads: rs_dag.STAGES["damper"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["damper"].mem_mb,
        runtime=rs_dag.STAGES["damper"].runtime_min,
    shell:
        R.shell("damper")


rule ga:
    input:
        R.inputs("ga"),
    output:
        R.outputs("ga"),
    params:
        cfg=R.params("ga"),
        overrides=R.stage_overrides("ga"),
    log:
        R.log("ga"),
    benchmark:
        R.benchmark("ga")
    threads: rs_dag.STAGES["ga"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["ga"].mem_mb,
        runtime=rs_dag.STAGES["ga"].runtime_min,
    shell:
        R.shell("ga")


rule simulate:
    input:
        R.inputs("simulate"),
    output:
        R.outputs("simulate"),
    params:
        cfg=R.params("simulate"),
        overrides=R.stage_overrides("simulate"),
    log:
        R.log("simulate"),
    benchmark:
        R.benchmark("simulate")
    threads: rs_dag.STAGES["simulate"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["simulate"].mem_mb,
        runtime=rs_dag.STAGES["simulate"].runtime_min,
    shell:
        R.shell("simulate")


rule suspension_report:
    input:
        R.inputs("suspension_report"),
    output:
        R.outputs("suspension_report"),
    params:
        cfg=R.params("suspension_report"),
        overrides=R.stage_overrides("suspension_report"),
    log:
        R.log("suspension_report"),
    benchmark:
        R.benchmark("suspension_report")
    threads: rs_dag.STAGES["suspension_report"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["suspension_report"].mem_mb,
        runtime=rs_dag.STAGES["suspension_report"].runtime_min,
    shell:
        R.shell("suspension_report")

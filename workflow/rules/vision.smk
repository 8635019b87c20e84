# Vision half (paper sections 3 and 4.1). Everything comes from the stage registry.

rule images:
    input:
        R.inputs("images"),
    output:
        R.outputs("images"),
    params:
        cfg=R.params("images"),
        overrides=R.stage_overrides("images"),
    log:
        R.log("images"),
    benchmark:
        R.benchmark("images")
    threads: rs_dag.STAGES["images"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["images"].mem_mb,
        runtime=rs_dag.STAGES["images"].runtime_min,
    shell:
        R.shell("images")


rule augment:
    input:
        R.inputs("augment"),
    output:
        R.outputs("augment"),
    params:
        cfg=R.params("augment"),
        overrides=R.stage_overrides("augment"),
    log:
        R.log("augment"),
    benchmark:
        R.benchmark("augment")
    threads: rs_dag.STAGES["augment"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["augment"].mem_mb,
        runtime=rs_dag.STAGES["augment"].runtime_min,
    shell:
        R.shell("augment")


rule autoencoder:
    input:
        R.inputs("autoencoder"),
    output:
        R.outputs("autoencoder"),
    params:
        cfg=R.params("autoencoder"),
        overrides=R.stage_overrides("autoencoder"),
    log:
        R.log("autoencoder"),
    benchmark:
        R.benchmark("autoencoder")
    threads: rs_dag.STAGES["autoencoder"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["autoencoder"].mem_mb,
        runtime=rs_dag.STAGES["autoencoder"].runtime_min,
    shell:
        R.shell("autoencoder")


rule decode:
    input:
        R.inputs("decode"),
    output:
        R.outputs("decode"),
    params:
        cfg=R.params("decode"),
        overrides=R.stage_overrides("decode"),
    log:
        R.log("decode"),
    benchmark:
        R.benchmark("decode")
    threads: rs_dag.STAGES["decode"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["decode"].mem_mb,
        runtime=rs_dag.STAGES["decode"].runtime_min,
    shell:
        R.shell("decode")


rule classifier:
    input:
        R.inputs("classifier"),
    output:
        R.outputs("classifier"),
    params:
        cfg=R.params("classifier"),
        overrides=R.stage_overrides("classifier"),
    log:
        R.log("classifier"),
    benchmark:
        R.benchmark("classifier")
    threads: rs_dag.STAGES["classifier"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["classifier"].mem_mb,
        runtime=rs_dag.STAGES["classifier"].runtime_min,
    shell:
        R.shell("classifier")


rule evaluate:
    input:
        R.inputs("evaluate"),
    output:
        R.outputs("evaluate"),
    params:
        cfg=R.params("evaluate"),
        overrides=R.stage_overrides("evaluate"),
    log:
        R.log("evaluate"),
    benchmark:
        R.benchmark("evaluate")
    threads: rs_dag.STAGES["evaluate"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["evaluate"].mem_mb,
        runtime=rs_dag.STAGES["evaluate"].runtime_min,
    shell:
        R.shell("evaluate")


rule vision_report:
    input:
        R.inputs("vision_report"),
    output:
        R.outputs("vision_report"),
    params:
        cfg=R.params("vision_report"),
        overrides=R.stage_overrides("vision_report"),
    log:
        R.log("vision_report"),
    benchmark:
        R.benchmark("vision_report")
    threads: rs_dag.STAGES["vision_report"].threads
    conda:
        "../envs/roadsense.yaml"
    resources:
        mem_mb=rs_dag.STAGES["vision_report"].mem_mb,
        runtime=rs_dag.STAGES["vision_report"].runtime_min,
    shell:
        R.shell("vision_report")

"""What MLflow tracking costs a `dvc repro` chain: in a temp copy at the tiny preset, the DAG is built once, then
`dvc repro -f` reruns every stage twice, writing to the copy's SQLite store and with the store unreachable (every
run stays spooled: what the stages cost without tracking). Prints each rerun's wall and the machine's busy CPU
seconds over it (from /proc/stat, so the detached writer processes count). Run from the repo root with the venv
active; an otherwise idle machine gives figures that compare:

    python benchmarks/tracking_cost.py
"""

import os
import time

from roadsense.testing import run, temp_project


def busy_cpu_s() -> float:
    """CPU seconds the whole machine has been busy (user, nice, system, irq, softirq) since boot."""
    with open("/proc/stat") as fh:
        user, nice, system, _idle, _iowait, irq, softirq = map(int, fh.readline().split()[1:8])
    return (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")


def timed(cmd, project, env) -> tuple[float, float]:
    cpu0, t0 = busy_cpu_s(), time.perf_counter()
    run(cmd, project, env=env, timeout=3000)
    wall = time.perf_counter() - t0
    time.sleep(1.0)   # a writer still finishing counts to its run
    return wall, busy_cpu_s() - cpu0


def main() -> None:
    with temp_project("roadsense-tracking-") as (project, env):
        params = project / "params.yaml"
        params.write_text(params.read_text().replace("preset: default", "preset: tiny", 1))
        run(["dvc", "repro"], project, env=env, timeout=3000)   # compiles the kernels, makes the store
        for label, uri in (("SQLite store", env["MLFLOW_TRACKING_URI"]), ("store unreachable", "http://127.0.0.1:9")):
            wall, cpu = timed(["dvc", "repro", "-f"], project, {**env, "MLFLOW_TRACKING_URI": uri})
            print(f"dvc repro -f, tiny preset, {label:17s}: wall {wall:6.1f} s, machine busy {cpu:6.1f} CPU s")


if __name__ == "__main__":
    main()

"""The `reproduction` stage: reports/reproduction.md (report/reproduction.py renders it)."""

from __future__ import annotations

from .. import paths
from ..io import write_text
from ..report.reproduction import markdown
from ..run_record import stage_run


def report(cfg) -> None:
    with stage_run("reproduction", cfg, last=True) as run:
        write_text(paths.REPRODUCTION_MD, markdown(cfg))
        run.log_artifact(paths.REPRODUCTION_MD)
        print(f"reproduction report: {paths.REPRODUCTION_MD}")

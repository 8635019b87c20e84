"""The `assumptions` stage: suspension/assumptions.py's study, written to results/assumptions/ and
reports/assumptions.md."""

from __future__ import annotations

from .. import paths
from ..io import write_csv, write_json, write_text
from ..report.assumptions import markdown
from ..suspension import assumptions as A
from ..run_record import stage_run


def stage(cfg) -> None:
    from ..plots import suspension as plots  # lazy: matplotlib

    with stage_run("assumptions", cfg) as run_:
        optimal, claims_ = A.run(cfg)
        table = A.summary(cfg, optimal)
        write_csv(paths.ASSUMPTIONS_OPTIMAL, optimal)
        write_csv(paths.ASSUMPTIONS_CLAIMS, claims_)
        head = table[table["headline"]]
        inside = table.groupby(["roughness", "stiffness_term", "spring_n_per_m", "passive"], sort=False)["paper_inside"].all()
        verdicts = A.claim_verdicts(cfg, claims_)
        write_csv(paths.ASSUMPTIONS_CLAIM_VERDICTS, verdicts)
        counts = verdicts.loc[verdicts["headline"], "verdict"].value_counts()
        result = {**{f"headline.{r.road}.median_a": r.median_a for r in head.itertuples()},
                  "n_sets": int(len(inside)), "n_sets_all_paper_inside": int(inside.sum()),
                  **{f"headline_claims_{v}": int(counts.get(v, 0)) for v in ("holds", "fails", "undecided")}}
        write_json(paths.ASSUMPTIONS_METRICS, result)
        plots.speed_study(optimal, {n: cfg.road(n).paper_current_a for n in cfg.roads}, paths.FIG_ASSUMPTIONS_SPEED)
        write_text(paths.ASSUMPTIONS_MD, markdown(cfg, table, verdicts, result))
        run_.log_metrics(result)
        run_.log_artifact(paths.ASSUMPTIONS_MD, paths.FIG_ASSUMPTIONS_SPEED)
        print(f"assumptions: {result['n_sets_all_paper_inside']} of {result['n_sets']} sets put all paper currents "
              f"inside their 5-95 % bands")

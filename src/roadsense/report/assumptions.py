"""reports/assumptions.md: Table 4 and the claims of section 4.2 under each set of unstated assumptions."""

from __future__ import annotations

import pandas as pd

from .. import paths
from ..suspension.assumptions import AssumptionSet

KEYS = ["roughness", "stiffness_term", "spring_n_per_m", "passive"]


def _label(key) -> str:
    return AssumptionSet(*key).label


def markdown(cfg, table: pd.DataFrame, verdicts: pd.DataFrame, result: dict) -> str:
    a = cfg.assumptions
    roads = list(dict.fromkeys(table["road"]))
    lines = ["# Table 4 under the paper's unstated assumptions", "",
             f"Preset `{cfg.preset}`, params hash `{cfg.params_hash()}`. {a.seeds} fresh ISO 8608 realisations per road "
             f"class (seeds {a.seed0}–{a.seed0 + a.seeds - 1}), each road at its own speed; optimal constant current "
             f"by a {a.scan_coarse} + {a.scan_fine}-point scan of {list(cfg.ga.current_bounds_a)} A (the GA's optimum "
             "within 0.01 A, tested). Roughness: Gd(n0) at the class's lower bound (geometric mean / 2), geometric "
             "mean, or upper bound (× 2). Passive: the reference car of eq. 4.1's ratios.", ""]
    t4 = pd.read_csv(paths.TABLE4_CSV).set_index("road")
    lines += ["Headline (params.yaml's assumptions, the GA on the DAG's own road profiles): " +
              ", ".join(f"{r} {t4.loc[r, 'current_a']:.4f} A" for r in roads if r in t4.index) + ".", ""]
    lines += ["## Optimal current: median [5–95 %] over seeds", "",
              "| assumption set | " + " | ".join(f"{r} (paper {cfg.road(r).paper_current_a})" for r in roads) +
              " | all four paper currents inside |", "|---|" + "---|" * (len(roads) + 1)]
    inside_sets = []
    for key, g in table.groupby(KEYS, sort=False):
        g = g.set_index("road")
        cells = [f"{g.loc[r, 'median_a']:.3f} [{g.loc[r, 'p5_a']:.3f}, {g.loc[r, 'p95_a']:.3f}]"
                 + (" ✓" if g.loc[r, "paper_inside"] else "") for r in roads]
        ok = bool(g["paper_inside"].all())
        if ok:
            inside_sets.append(_label(key))
        head = " **(params.yaml)**" if g["headline"].any() else ""
        lines.append(f"| {_label(key)}{head} | " + " | ".join(cells) + f" | {'**yes**' if ok else 'no'} |")
    lines += ["", "✓: the paper's current lies inside that road's band.", "",
              ("Sets that put all four paper currents inside their bands: " + "; ".join(inside_sets) + ".")
              if inside_sets else "No set puts all four paper currents inside their bands.", ""]
    texts = verdicts.drop_duplicates("claim").set_index("claim")["text"]
    conf = f"{cfg.verdict.confidence:.0%}"
    lines += [f"## Claims of section 4.2 over {a.seeds} realisations", "",
              f"A claim **holds** when each of its quantities' {conf} interval over the realisations lies on the "
              "paper's side, **fails** when one lies on the other side, and is *undecided* otherwise.", ""]
    lines += [f"{j + 1}. {t}" for j, t in texts.items()]
    lines += ["", "| assumption set | " + " | ".join(str(j + 1) for j in texts.index) + " |",
              "|---|" + "---|" * len(texts)]
    mark = {"holds": "**holds**", "fails": "**fails**", "undecided": "*undecided*"}
    for key, g in verdicts.groupby(KEYS, sort=False):
        v = g.set_index("claim")["verdict"]
        head = " **(params.yaml)**" if g["headline"].any() else ""
        lines.append(f"| {_label(key)}{head} | " + " | ".join(mark[v[j]] for j in texts.index) + " |")
    lines += ["", "Under params.yaml's set, each quantity's mean [interval]:", ""]
    for r in verdicts[verdicts["headline"]].itertuples():
        lines.append(f"{r.claim + 1}. {mark[r.verdict]}: {r.intervals}")
    lines += ["", f"Under params.yaml's set {claim_counts(result)}. {result['n_sets_all_paper_inside']} of "
              f"{result['n_sets']} sets put all four paper currents inside.", "",
              "Optimal current against speed (params.yaml's set): figures/assumptions_speed.png; every row: "
              f"`{paths.ASSUMPTIONS_OPTIMAL}`, `{paths.ASSUMPTIONS_CLAIMS}`, `{paths.ASSUMPTIONS_CLAIM_VERDICTS}`."]
    return "\n".join(lines) + "\n"


def claim_counts(study: dict) -> str:
    """"5 claims hold, 2 fail and 1 is undecided" from the assumption study's metrics."""
    n = {v: study[f"headline_claims_{v}"] for v in ("holds", "fails", "undecided")}
    one = {k: v == 1 for k, v in n.items()}
    return (f"{n['holds']} claim{' holds' if one['holds'] else 's hold'}, {n['fails']} fail{'s' if one['fails'] else ''} "
            f"and {n['undecided']} {'is' if one['undecided'] else 'are'} undecided")

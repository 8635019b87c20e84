"""Every artifact path, in one place: stages write them, the DAG registry declares them.
Paths are relative to the project root (stages run there); `{road}` is the per-road wildcard."""

ROAD_CSV = "results/roads/{road}.csv"
ROAD_META = "results/roads/{road}.json"
DAMPER_LOOPS = "results/suspension/damper_loops.csv"
GA_RESULT = "results/suspension/ga/{road}.json"
GA_HISTORY = "results/suspension/ga/{road}_history.csv"
SIM_TIMESERIES = "results/suspension/sim/{road}_timeseries.csv"
SIM_PSD = "results/suspension/sim/{road}_psd.csv"
SIM_RMS = "results/suspension/sim/{road}_rms.json"
TABLE4_CSV = "results/suspension/table4.csv"
RMS_CSV = "results/suspension/rms.csv"
SUSPENSION_METRICS = "results/suspension/metrics.json"
TABLE4_MD = "reports/table4.md"
FIG3 = "reports/figures/fig3_mr_damper.png"
FIG4B = "reports/figures/fig4b_road_profiles.png"
FIG11 = "reports/figures/fig11_time_response.png"
FIG12 = "reports/figures/fig12_psd.png"
LOG = "results/logs/{stage}.log"
BENCHMARK = "results/benchmarks/{stage}.tsv"


def fill(template: str, **kw) -> str:
    return template.format(**kw)

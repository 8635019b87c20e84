# Two commands do all the set-up on a fresh machine (Python 3.11):
#   make reproduce   -> venv + pinned install + `snakemake -j2` on the default preset + reports/report.html
#   make test        -> venv + pinned install + the test suite (tiny preset, CPU; no root, no system package)
#   make test-all    -> the full tier (CI: .ci/run): adds the install from scratch, the MLflow server and its UI in
#                       headless Chromium (installed with apt-get when missing: root), own data, the DVC experiment grid
#   make test-cluster -> the tiny DAG through workflow/profiles/slurm on a local single-node SLURM (root; apt)
# `make reproduce PRESET=paper` picks a preset (default: params.yaml's). Paths are quoted: a checkout
# path with spaces works (tested: tests/e2e/test_pipeline.py runs these recipes from such a path).
VENV ?= .venv
BIN := $(VENV)/bin
PYTHON ?= python3.11
PRESET ?=
RUN := PATH="$(CURDIR)/$(BIN):$$PATH"
SMK_CONFIG := $(if $(PRESET),--config preset=$(PRESET))

# venv + requirements.lock with uv (bootstrapped into the venv with pip) + the project editable
$(BIN)/.installed: requirements.lock pyproject.toml workflow/scripts/install.sh
	workflow/scripts/install.sh "$(VENV)" "$(PYTHON)"
	touch "$@"

.PHONY: install reproduce test test-all test-slow test-cluster
install: $(BIN)/.installed

reproduce: install
	$(RUN) snakemake -j2 --workflow-profile workflow/profiles/default $(SMK_CONFIG)
	$(RUN) snakemake --report reports/report.html $(SMK_CONFIG)

# two pytest-xdist workers, a test module each at a time (its module fixtures built once), in collection order:
# tests/conftest.py puts the two tiny-DAG modules first, so each worker starts one and the unit tests fill in
TEST_WORKERS ?= 2
XDIST := -n $(TEST_WORKERS) --dist loadscope --no-loadscope-reorder
test: install
	$(RUN) "$(BIN)/pytest" -q $(XDIST)

test-all: install
	$(RUN) "$(BIN)/pytest" -q $(XDIST) -m 'not slow and not cluster'

test-slow: install
	$(RUN) "$(BIN)/pytest" -q -m slow

# root: starts munged, slurmctld and slurmd (workflow/scripts/local-slurm.sh) and stops them afterwards
test-cluster: install
	$(RUN) "$(BIN)/pytest" -q -rP -m cluster tests/e2e/test_cluster.py

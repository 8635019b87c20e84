# Two commands do all the set-up on a fresh machine (Python 3.11):
#   make reproduce   -> venv + pinned install + `snakemake -j2` on the default preset + reports/report.html
#   make test        -> venv + pinned install + the test suite (tiny preset, CPU)
#   make test-cluster -> the tiny DAG through workflow/profiles/slurm on a local single-node SLURM (root; apt)
VENV ?= .venv
BIN := $(VENV)/bin
PYTHON ?= python3.11

$(BIN)/.installed: requirements.lock pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements.lock
	$(BIN)/pip install -q --no-deps -e .
	touch $@

.PHONY: install reproduce test test-slow test-cluster
install: $(BIN)/.installed

reproduce: install
	PATH=$(CURDIR)/$(BIN):$$PATH snakemake -j2 --workflow-profile workflow/profiles/default
	PATH=$(CURDIR)/$(BIN):$$PATH snakemake --report reports/report.html

test: install
	PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/pytest -q

test-slow: install
	PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/pytest -q -m slow

# root: starts munged, slurmctld and slurmd (workflow/scripts/local-slurm.sh) and stops them afterwards
test-cluster: install
	PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/pytest -q -rP -m cluster tests/e2e/test_cluster.py

# One-command set-up: every target that needs Python installs the .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint serve bench bench-service clean paper-model browser dashboard-figures

install: $(STAMP)

# constraints.txt: the versions the suite last passed with (its header says how to renew it)
$(STAMP): pyproject.toml constraints.txt
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# Two pytest workers (pytest-xdist) on the machine's 2 cores; hypothesis keeps its files out
# of the checkout. Temporary files (SQLite databases, models, campaigns, PostgreSQL's data) go
# to tmpfs where there is one: an fsync costs nothing there, 1-8 ms on the disk, and the SQLite
# tests commit with synchronous=FULL (test_bridges.py: 91 s -> 57 s). TEST_TMPDIR overrides.
TEST_TMPDIR ?= $(if $(wildcard /dev/shm),/dev/shm,$${TMPDIR:-/tmp})
test: install browser
	TMPDIR=$(TEST_TMPDIR) HYPOTHESIS_STORAGE_DIRECTORY=$(TEST_TMPDIR)/bridgesafe-hypothesis $(BIN)/python -m pytest -q -n 2

# The distribution's headless Chromium for the dashboard's browser tests (Playwright drives
# /usr/bin/chromium; never `playwright install`). Needs root (CI runs as root) the first time.
browser:
	test -x /usr/bin/chromium || (apt-get update && apt-get install -y --no-install-recommends chromium)

# Screenshots of the dashboard for README.md, written into docs/figures/dashboard/
dashboard-figures: install browser
	$(BIN)/python benchmarks/dashboard_screenshots.py --out docs/figures/dashboard

lint: install
	$(BIN)/ruff check simcore app tests benchmarks
	$(BIN)/mypy simcore app

# make serve PORT=8000 HOST=127.0.0.1 WORKERS=1 (several workers: use PostgreSQL, docs/service.md)
# HOST only from the command line (a shell's HOST variable must not open the port to the network)
HOST := 127.0.0.1
PORT ?= 8000
WORKERS ?= 1
serve: install
	$(BIN)/python -m app.cli serve --host $(HOST) --port $(PORT) --workers $(WORKERS)

bench-service: install
	$(BIN)/python benchmarks/bench_service.py --write

bench: install
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache

# Regenerate every committed dataset of the paper's bridge, the shipped model models/paper-23m/1
# and the study figures (after a physics change; ~30 min on 2 cores). See docs/surrogate.md.
PAPER := models/paper-23m/datasets
GEN := $(BIN)/python -m simcore generate --workers 2
PAPER_MODEL_DESCRIPTION := Default predictive surrogate of the paper's 23.1 m bridge: per output a lognormal single-passage distribution (physics-normalised power law plus Bayesian-regularised tanh networks: 10 neurons for the mean of the bridge responses, 3 for the vehicle indices, 2 for each log-variance), trained on 1600 of 2000 envelope-plan car31 passages (German low interference, 1-80 m), surrogate error and metrics from the other 400, gated on 300 fresh envelope passages; feature ranges are the sampling envelope.
paper-model: install
	rm -f $(PAPER)/*-seed*.csv $(PAPER)/*-seed*.json $(PAPER)/worst-points.json models/paper-23m/streams/*
	mkdir -p models/paper-23m/streams
	$(GEN) --plan envelope --n-samples 2000 --seed 1 --out $(PAPER)/envelope-n2000-seed1.csv
	$(GEN) --plan table3 --n-samples 100 --seed 101 --out $(PAPER)/table3-n100-seed101.csv
	$(GEN) --plan table3 --n-samples 600 --seed 301 --out $(PAPER)/table3-n600-seed301.csv
	$(GEN) --plan envelope --n-samples 300 --seed 102 --out $(PAPER)/envelope-n300-seed102.csv
	$(GEN) --plan scatter --n-samples 20 --seed 0 --out $(PAPER)/scatter-n20-seed0.csv
	$(GEN) --plan points --points $(PAPER)/extended-points.json --n-samples 200 --seed 7 \
		--out $(PAPER)/extended-n200-seed7.csv
	$(BIN)/python -m simcore train $(PAPER)/envelope-n2000-seed1.csv --seed 0 --out .venv/paper-23m-v1.npz
	$(BIN)/python -m simcore worst-points .venv/paper-23m-v1.npz --dataset $(PAPER)/envelope-n300-seed102.csv \
		--n 5 --out $(PAPER)/worst-points.json
	$(GEN) --plan points --points $(PAPER)/worst-points.json --n-samples 100 --seed 8 \
		--out $(PAPER)/worst-n100-seed8.csv
	rm -rf models/paper-23m/1
	$(BIN)/python -m simcore export .venv/paper-23m-v1.npz --bridge-id paper-23m --version 1 --models-dir models \
		--gate-dataset $(PAPER)/envelope-n300-seed102.csv --description "$(PAPER_MODEL_DESCRIPTION)"
	$(GEN) --plan table3 --n-samples 2000 --seed 0 --out $(PAPER)/table3-n2000-seed0.csv
	$(BIN)/python -m simcore stream --n 200 --seed 401 --e-factor 1.0 --workers 2 --out models/paper-23m/streams/healthy-n200-seed401.jsonl
	$(BIN)/python -m simcore stream --n 200 --seed 402 --e-factor 0.9 --workers 2 --out models/paper-23m/streams/e090-n200-seed402.jsonl
	$(BIN)/python -m simcore stream --n 200 --seed 403 --e-factor 0.85 --workers 2 --out models/paper-23m/streams/e085-n200-seed403.jsonl
	$(BIN)/python -m simcore study --dataset $(PAPER)/table3-n2000-seed0.csv --fresh $(PAPER)/table3-n100-seed101.csv \
		--scatter $(PAPER)/scatter-n20-seed0.csv --out-dir docs/figures/surrogate --workers 2

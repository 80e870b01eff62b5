# bakgrasp — set-up, pipeline, tests. Every target installs what it needs first (idempotent).
SHELL      := /bin/bash
PYTHON     ?= python3
VENV       ?= .venv
PY         := $(VENV)/bin/python
PROFILE    ?= quick
# The install stamp is keyed on the lock and the package metadata: change either and `make` reinstalls.
LOCK_HASH  := $(shell cat requirements.lock pyproject.toml | sha256sum | cut -c1-16)
STAMP      := $(VENV)/.installed-$(LOCK_HASH)
export DVC_NO_ANALYTICS := 1
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup sysdeps repro test test-fast lint format ui bench readme readme-check lock clean-data

setup: sysdeps $(STAMP)

sysdeps:
	@bash scripts/ensure_sysdeps.sh

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): requirements.lock pyproject.toml | $(VENV)/bin/python
	$(PY) -m pip install -q --upgrade "pip>=24" "setuptools>=68" wheel
	$(PY) -m pip install -q -r requirements.lock
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@rm -f $(VENV)/.installed-*
	@touch $@
	@echo "[setup] environment ready ($(VENV), lock $(LOCK_HASH))"

## make repro [PROFILE=quick|paper]: compose params.yaml from conf/ for the profile, then dvc repro
repro: setup
	$(PY) -m bakgrasp.config compose profile=$(PROFILE) --out params.yaml
	BAKGRASP_PYTHON="$(abspath $(PY))" $(VENV)/bin/dvc repro
	@echo "[repro] your metrics against the committed ones (dvc metrics diff HEAD), then their 95 % intervals:"
	-@$(VENV)/bin/dvc metrics diff HEAD --precision 4
	@$(PY) -m bakgrasp.pipeline.repro_check

## make test: the whole suite (tiny configs, two workers; under 10 minutes on 2 cores), the 15 slowest listed
test: setup
	$(PY) -m pytest -q -n 2 --durations=15

test-fast: setup
	$(PY) -m pytest -q -n 2 -m "not slow"

## make lint: ruff's formatter (check only) and linter, as configured in pyproject.toml; make format rewrites
lint: setup
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .

format: setup
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

## make ui: MLflow UI on http://127.0.0.1:5000 over the project's mlflow.db
ui: setup
	$(VENV)/bin/mlflow ui --backend-store-uri sqlite:///$(CURDIR)/mlflow.db --host 127.0.0.1 --port 5000

## make bench: every speed benchmark in benchmarks/ (each prints figures, last line JSON, kept in reports/benchmarks/)
bench: setup
	$(PY) scripts/bench.py

## make readme: rewrite README's generated blocks from the committed reports; readme-check: fail if they differ
readme: setup
	$(PY) -m bakgrasp.pipeline.readme

readme-check: setup
	$(PY) -m bakgrasp.pipeline.readme --check

## make lock: refresh requirements.lock from the current venv (after changing pins in pyproject.toml)
lock: $(VENV)/bin/python
	$(PY) -m pip install -q -e .
	$(PY) -m pip freeze --exclude-editable | grep -v '^bakgrasp' > requirements.lock

clean-data:
	rm -rf data reports/*.json reports/ingest

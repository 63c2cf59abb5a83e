# epog — set-up, tests, the default run and benchmarks. `make install` then `make test`.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
export LITELLM_LOCAL_MODEL_COST_MAP := True

.PHONY: install test test-all run bench lint fuzz versions clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml requirements.lock
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q pip==26.3
	$(BIN)/pip install -q -c requirements.lock -e ".[test,lint]"
	touch $@

test: install
	$(BIN)/pytest -q

test-all: install  ## includes the slow tests (needs `make install-local`)
	$(BIN)/pytest -q -m ""

run: install
	$(BIN)/epog run

bench: install
	$(BIN)/python benchmarks/run_all.py

fuzz: install  ## the long run of the seeded fuzzing of house and scene files (the suite runs 340 cases)
	$(BIN)/python tests/fuzz_houses.py --seed $${SEED:-25} --houses 3000 --scenes 400 --episodes 40

lint: install  ## ruff (rules explained in pyproject.toml), mypy (scene, planning, bench), the import contracts
	$(BIN)/ruff check epog_cli tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/lint-imports

versions: install  ## record the behaviour digests after bumping a results version (docs/versions.md)
	$(BIN)/python -m epog_cli.behaviour --record

clean:
	rm -rf $(VENV) build dist *.egg-info

-include Makefile.local-model

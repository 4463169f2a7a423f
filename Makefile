# Two entry points for a fresh machine: `make demo` (the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MORL_STAMP := $(VENV)/.installed-morl

.PHONY: demo test test-fast install install-morl lint docs eum-weights clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[ray,dev,render]"
	touch $(STAMP)

install: $(STAMP)

## PGMORL (docs/pgmorl.md): the extra, then morl-baselines without its declared dependencies
## (pycddlib==2.1.6 has no wheel and PGMORL never imports it; what PGMORL imports is in the extra).
$(MORL_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[ray,dev,render,morl]"
	$(BIN)/python -m pip install --quiet -c constraints.txt --no-deps morl-baselines
	touch $(MORL_STAMP)

install-morl: $(MORL_STAMP)

## The main job: the quick study, then its report (results/quick, results/quick-report).
## `held-out` adds held-out returns to runs of a results/quick from before runs made them.
demo: $(STAMP)
	$(BIN)/omopso-rl study studies/quick.toml --out results/quick
	$(BIN)/omopso-rl held-out results/quick --quiet
	$(BIN)/omopso-rl report results/quick --out results/quick-report --force
	@echo "report: results/quick-report/index.html"

## The test suite (with PGMORL's extra, so that its tests run).
test: $(MORL_STAMP)
	$(BIN)/python -m pytest -q

## The fast tier: no whole study, run, kill/resume, Ray, rendering or PGMORL (markers `slow`,
## `morl`); without the PGMORL extra.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not morl"

## Lint, format, types (mypy on src/, pyproject.toml's [tool.mypy]) and the import contract
## (import-linter, pyproject.toml's [tool.importlinter]); CI runs it before the tests.
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/mypy src/omopso_rl
	$(BIN)/lint-imports

## The API reference (docs/api/index.html): the public names of omopso_rl and their docstrings,
## built offline by pdoc; a warning fails it (MuJoCo's import runs glfw's version probe, which
## pdoc allows only with PDOC_ALLOW_EXEC).
docs: $(STAMP)
	rm -rf docs/api
	PDOC_ALLOW_EXEC=1 PYTHONWARNINGS=error $(BIN)/pdoc omopso_rl '!omopso_rl\..*' --docformat markdown --no-search --output-directory docs/api
	@echo "API reference: docs/api/index.html"

## Remake the EUM weight sets that ship with the package (src/omopso_rl/data/eum_weights_<m>.csv,
## 2 to 8 objectives) with pymoo; `git diff` then shows whether this CPU gives other bits.
eum-weights: $(STAMP)
	$(BIN)/python -c "from omopso_rl.analysis.indicators import make_shipped_weights as m; m('src/omopso_rl/data')"

clean:
	rm -rf $(VENV) results

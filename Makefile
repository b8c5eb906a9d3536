# Two commands set everything up on a machine with Python 3.11 and pip:
#   make run    create .venv if absent, install, run the main job (into runs/latest,
#               ignored by git; `make reference` regenerates the committed results/latest)
#   make test   create .venv if absent, install (and Debian's Chromium for the browser
#               test of report.html, scripts/install-browser), lint, run the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run reference test test-slow lint format install clean browser

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Reinstall only when the project's requirements change.
$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[test,robots,qp,dask]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/ndqp run paper --out runs/latest --resume
	$(BIN)/ndqp validate runs/latest

# The committed reference run: the paper matrix anew, its validation, its performance
# figures and the README's results block (rewrites tracked files under results/latest).
reference: $(STAMP)
	$(BIN)/ndqp run paper --out results/latest --overwrite
	$(BIN)/ndqp validate results/latest
	$(BIN)/ndqp perf --out results/latest
	$(BIN)/ndqp report results/latest --readme README.md

# Debian's Chromium and its driver, for the browser test of report.html (needs root or sudo).
browser:
	scripts/install-browser

test: $(STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest

# The checks too long for CI (minutes): marked @pytest.mark.slow.
test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache

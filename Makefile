# rabbit: every target sets up what it needs (a fresh machine needs only Python, pip and gcc).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= out

.PHONY: setup generate test lint format demo gaits bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

generate: setup
	$(BIN)/python -m codegen

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check codegen rabbit tests bench
	$(BIN)/ruff format --check codegen rabbit tests bench

format: setup
	$(BIN)/ruff format codegen rabbit tests bench
	$(BIN)/ruff check --fix codegen rabbit tests bench

gaits: setup
	$(BIN)/python -m rabbit.gait optimize --gait all

demo: setup
	$(BIN)/python -m rabbit.simulate --scenario paper-step --out $(OUT)/paper-step
	$(BIN)/python -m rabbit.simulate --scenario paper-sine --out $(OUT)/paper-sine
	@echo "figures, animation and results: $(OUT)/paper-step/ and $(OUT)/paper-sine/"
	@echo "  (gait family, M = 5, 150 N m limit, strict friction cone mu = 0.7)"

bench: setup
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) build .pytest_cache .ruff_cache

# rabbit: every target sets up what it needs (a fresh machine needs only Python, pip and gcc).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= out

.PHONY: setup lock generate test test-fast lint format demo gaits bench docs clean sanitize sanitize-build

setup: $(STAMP)

# The development environment is pinned by constraints.txt (every package, pip included);
# pyproject.toml keeps ranges for people who install the library into their own environment.
LOCK   := constraints.txt

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --constraint $(LOCK) --upgrade pip
	$(BIN)/python -m pip install --quiet --constraint $(LOCK) -e '.[test]'
	touch $(STAMP)

# Re-resolve the newest versions that pyproject.toml allows, in a throw-away venv, and pin
# them all (test and docs extras included) in constraints.txt.
LOCK_VENV := build/lock-venv

lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install --quiet -e '.[test,docs]'
	{ echo "# The pinned development environment (make setup installs it; make lock refreshes it)."; \
	  echo "# Resolved by make lock with $$($(LOCK_VENV)/bin/python --version) on $$(uname -sm)."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --all --exclude-editable --exclude setuptools; } > $(LOCK).tmp
	mv $(LOCK).tmp $(LOCK)
	rm -rf $(LOCK_VENV)
	@echo "pinned $$(grep -vc '^#' $(LOCK)) packages in $(LOCK)"

generate: setup
	$(BIN)/python -m rabbit_codegen

# Every test (what .ci/run runs); test-fast: the unit layer alone (tests/unit, under a minute).
# The layers: tests/unit (kernels, maps, tables, binding), tests/closed_loop (runs of the C
# core's loop, the studies), tests/cli (the commands, their files and errors) and tests/toolchain
# (codegen, the MuJoCo export, compiling, sanitizers, the wheel, the optimizer).
# make test runs on $(TEST_JOBS) pytest-xdist workers, a test file per worker at a time (a file's
# fixtures and folders stay on one worker; each worker builds into its own cache).
TEST_JOBS ?= 2

test: setup
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadfile

test-fast: setup
	$(BIN)/python -m pytest tests/unit

lint: setup
	$(BIN)/ruff check codegen rabbit tests bench
	$(BIN)/ruff format --check codegen rabbit tests bench

format: setup
	$(BIN)/ruff format codegen rabbit tests bench
	$(BIN)/ruff check --fix codegen rabbit tests bench

# ASan + UBSan build of the C core (core/*.c), the generated kernels (generated/*.c) and the
# examples in $(SANITIZE_DIR), then the checks of tests/c_checks.py on it: paper-step and
# paper-disturbance (every step == steps.csv of the Python run), the bad run files (exit 2,
# one line) and a run-file fuzz; any sanitizer report fails. -O0: the generated kernels
# compile in seconds. float-cast-overflow is not part of -fsanitize=undefined in gcc.
SANITIZE_DIR ?= build/sanitize
SANITIZE_FLAGS := -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all \
	-fno-omit-frame-pointer
FUZZ_CASES ?= 400
FUZZ_SECONDS ?= 30

sanitize-build:
	$(MAKE) -C examples -j2 BIN=$(abspath $(SANITIZE_DIR)) LIBBUILD=$(abspath $(SANITIZE_DIR))/lib \
		CFLAGS='-O0 -std=c99 -Wall -Wextra -pedantic -Werror $(SANITIZE_FLAGS)'

sanitize: setup sanitize-build
	$(BIN)/python tests/c_checks.py $(SANITIZE_DIR) --fuzz-cases $(FUZZ_CASES) --fuzz-seconds $(FUZZ_SECONDS)

gaits: setup
	$(BIN)/python -m rabbit.gait optimize --gait all

demo: setup
	$(BIN)/python -m rabbit.simulate --scenario paper-step --out $(OUT)/paper-step
	$(BIN)/python -m rabbit.simulate --scenario paper-sine --out $(OUT)/paper-sine
	@echo "figures, animation and results: $(OUT)/paper-step/ and $(OUT)/paper-sine/"
	@echo "  (gait family, M = 5, 150 N m limit, stick-slip contact mu = 0.7, one-tick disturbance observer, torque filter)"

bench: setup
	$(BIN)/python -m bench

# API reference (pdoc) of the Python packages: docs/api/index.html.
DOCS_STAMP := $(VENV)/.docs-stamp

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet --constraint $(LOCK) -e '.[docs]'
	touch $(DOCS_STAMP)

# rabbit's __all__ lists its API names, not its subpackages, so pdoc is given each public
# submodule of rabbit explicitly (rabbit_codegen has no __all__: pdoc walks it by itself).
DOCS_MODULES = rabbit $(subst /,.,$(sort $(patsubst %/__init__.py,%,$(wildcard rabbit/[a-z]*/__init__.py)) \
	$(patsubst %.py,%,$(wildcard rabbit/[a-z]*.py)))) rabbit_codegen

docs: $(DOCS_STAMP)
	rm -rf docs/api
	$(BIN)/python -m pdoc -o docs/api $(DOCS_MODULES)
	@echo "API reference: docs/api/index.html"

clean:
	rm -rf $(VENV) build .pytest_cache .ruff_cache

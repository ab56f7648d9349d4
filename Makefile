# arm5-pin: `make demo` runs the main job, `make test` runs every test.
# Both create (or reuse) .venv and install what they need, Debian packages included.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
PORT   ?= sim
OUT    ?= out
# pytest's arguments for `make test`: two worker processes; tests that share a folder of the
# tree carry an xdist_group mark and run in one process (`make test PYTEST_ARGS=` runs serially)
PYTEST_ARGS ?= -n 2 --dist loadgroup
# numba's compiled kernels, kept between runs and shared by every clone of the same code
# (src/arm5_pin/_numba.py): the first compile takes minutes, a warm start seconds
export NUMBA_CACHE_DIR ?= $(or $(XDG_CACHE_HOME),$(HOME)/.cache)/arm5-pin/numba

.PHONY: setup system demo test lint bench firmware urdf clean

setup: system $(STAMP)

system:
	@bash scripts/setup-system.sh

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev,notebooks]"
	@touch $@

$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e ".[dev,notebooks,bench]"
	@touch $@

demo: setup
	$(BIN)/arm5 demo --out $(OUT) --port $(PORT)

test: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest $(PYTEST_ARGS)

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# every benchmark prints its tables; docs/benchmarks.md gets them (benchmarks/splice_doc.py)
bench: setup $(BENCH_STAMP)
	@mkdir -p $(OUT)/bench
	@for script in benchmarks/bench_*.py; do \
		echo "== $$script"; name=$$(basename $$script); \
		$(BIN)/python $$script > $(OUT)/bench/$$name.md || exit 1; cat $(OUT)/bench/$$name.md; \
	done
	$(BIN)/python benchmarks/splice_doc.py $(OUT)/bench docs/benchmarks.md

firmware: system
	$(MAKE) -C firmware

urdf: setup
	$(BIN)/arm5 urdf -o urdf/arm5.urdf

clean:
	rm -rf $(OUT) firmware/build firmware/sim/build firmware/test/build

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# make install / make demo: the core and figures; make test / make check: every extra the tests exercise.
EXTRAS ?= plot
TEST_EXTRAS ?= dev,plot,ray,planning,mujoco

.PHONY: install demo test check bench reference clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

install: $(BIN)/activate
	$(BIN)/pip install --quiet -e ".[$(EXTRAS)]"

demo: install
	$(BIN)/python -m sbaes.demo

test: EXTRAS = $(TEST_EXTRAS)
test: install
	$(BIN)/python -m pytest -q

# While working: every test but the long physics runs (marked slow), under a minute on two cores.
check: EXTRAS = $(TEST_EXTRAS)
check: install
	$(BIN)/python -m pytest -q -m "not slow"

bench: install
	$(BIN)/python bench/throughput.py

# The runs behind docs/figures/ and docs/experiments.md (an hour on two cores; resumable).
RUNS ?= runs/reference
reference: EXTRAS = plot
reference: install
	$(BIN)/python bench/reference_runs.py --runs $(RUNS)

clean:
	rm -rf $(VENV) runs build *.egg-info

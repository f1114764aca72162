# Set-up and the two commands the README promises. Everything lives in a project-local virtualenv.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install run test lint bench clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0        # the CPU wheel; a looser pin pulls a multi-GB CUDA build
	$(PY) -m pip install -q -e '.[test]'
	$(PY) -m pip install -q --no-deps openpi-client==0.1.2   # the upstream peer of our policy server (it pins numpy<2; works on 2)
	touch $(STAMP)

install: $(STAMP)

run: install                                      ## one short episode on the embedded default (lift_brick)
	$(VENV)/bin/esk run $(ARGS)

test: install                                     ## the whole test suite
	$(PY) -m pytest -q $(ARGS)

lint: install                                     ## ruff, as CI runs it
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: install                                    ## benchmarks (figures, not pass/fail); each prints its own table
	$(PY) benchmarks/engine_overhead.py
	$(PY) benchmarks/loop_vs_bare.py
	$(PY) benchmarks/summary_throughput.py
	$(PY) benchmarks/sweep_throughput.py

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache

# loki-exp: the two set-up commands are `make install` and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip

.PHONY: install test test-full tables results-runs train smoke bundle bench clean

install:  ## virtual environment with everything (CPU torch first, so no CUDA build is pulled)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install torch==2.13.0
	$(PIP) install -e ".[dev]"

test:  ## the default test suite (slow tests excluded)
	$(PY) -m pytest -m "not slow" -q

test-full:  ## every test, the slow ones included
	$(PY) -m pytest -q

train:  ## the main job
	$(PY) -m loki_exp +experiment=ours_ic_sg

smoke:  ## the whole path on tiny data in under a minute
	$(PY) -m loki_exp +experiment=ours_ic_sg debug=smoke

# `make tables` re-tabulates the committed runs: results/runs -> results/{tables,figures,runs.csv}
# (byte-identical tables, tested). `make tables RUNS="multirun/table2_3/DIR ..."` tabulates live
# sweeps into results_out/ instead (OUT= to choose).
tables:  ## paper tables and figures from RUNS (default results/runs, into results/)
	$(PY) -m loki_exp.results $(or $(RUNS),results/runs) --out $(or $(OUT),$(if $(RUNS),results_out,results))

# `make results-runs SWEEPS="multirun/table2_3/DIR multirun/annotation_frequency/DIR"` copies each
# sweep's runs (metrics.json, .hydra/overrides.yaml, sweep.json; no checkpoints) into
# results/runs/<sweep name>/, replacing what was there for that sweep.
results-runs:  ## copy finished sweeps' runs into results/runs (SWEEPS=...)
	$(PY) -m loki_exp.results.export $(SWEEPS) --dest $(or $(DEST),results/runs)

# `make bundle RUN=outputs/ours_ic_sg/DATE` writes that run's model (weights, composed model config, card
# with its training command and test metrics) into src/loki_exp/pretrained/<experiment_name>/, the
# default model of `python -m loki_exp.predict`.
bundle:  ## bundle a finished run's model into the package (RUN=run folder)
	$(if $(RUN),,$(error RUN= a finished run folder is needed, e.g. make bundle RUN=outputs/ours_ic_sg/DATE))
	$(PY) -m loki_exp.predict bundle $(RUN)

bench:  ## speed benchmarks that print their figures (FLOPs, fractions of a matmul peak, where a step's time goes, two cores two ways; issue 13)
	$(PY) benchmarks/throughput.py
	$(PY) benchmarks/flops.py
	$(PY) benchmarks/op_times.py
	$(PY) benchmarks/two_cores.py

clean:
	rm -rf outputs multirun results_out .pytest_cache

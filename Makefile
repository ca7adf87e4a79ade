# pter-lab: `make serve` runs the lab, `make test` runs every test. Both create .venv first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: serve run test bench bench-all bench-mujoco results lint scenarios screenshots clean study study-quick

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

serve: $(STAMP)  ## the browser lab on the bundled base arc, impedance law
	$(VENV)/bin/pter-lab serve --path paths/base_arc.yaml --law impedance

run: $(STAMP)  ## one bundled scripted drag, headless
	mkdir -p out
	$(VENV)/bin/pter-lab run scenarios/guided_base_arc.yaml --json out/guided_base_arc.json --plot out/guided_base_arc.png

# every core, a test file a worker (pytest-xdist); then the real-time browser tests alone, unloaded
test: $(STAMP)  ## every test (browser tests need Debian's chromium: apt-get install chromium)
	$(PY) -m pytest -n auto --dist loadfile -m "not browser"
	$(PY) -m pytest -m browser

lint: $(STAMP)
	$(VENV)/bin/ruff check pter_lab tests benchmarks tools

bench: $(STAMP)  ## the quick speed and accuracy figures (not tests; docs/benchmarks.md)
	$(PY) benchmarks/bench_physics.py
	$(PY) benchmarks/bench_friction.py
	$(PY) benchmarks/bench_translators.py
	$(PY) benchmarks/bench_paths.py
	$(PY) benchmarks/bench_batch.py --quick

bench-all: bench  ## every benchmark (about an hour on 2 cores)
	$(PY) benchmarks/bench_fuzz.py
	$(PY) benchmarks/bench_sensing.py --seeds 2
	$(PY) benchmarks/bench_estimators.py
	$(PY) benchmarks/bench_predictive.py
	$(PY) benchmarks/bench_batch.py
	$(PY) benchmarks/bench_batch_kalman.py
	$(PY) benchmarks/bench_inputs.py
	$(PY) benchmarks/bench_serve.py --no-browser
	$(PY) benchmarks/bench_serve.py

bench-mujoco: $(STAMP)  ## MuJoCo on P-TER's drive beside the batch engine (installs the mujoco extra; ~3 min)
	$(PY) -m pip install --quiet -e '.[mujoco]'
	$(PY) benchmarks/bench_mujoco.py

study: $(STAMP)  ## the bundled study, all 240 users, on the batch engine, 2 local worker processes (~5 min here: see README)
	$(VENV)/bin/pter-lab study studies/passive_laws.yaml --workers 2 --engine batch --out out/passive_laws

study-quick: $(STAMP)  ## the bundled study with 12 users (2 training, 10 reported), a quick look (~1 min, batch engine)
	$(VENV)/bin/pter-lab study studies/passive_laws.yaml --users 12 --workers 2 --engine batch --out out/passive_laws_12

results: $(STAMP)  ## the README's results table
	$(PY) tools/results.py

scenarios: $(STAMP)  ## regenerate the bundled guided drags
	$(PY) tools/make_scenarios.py

screenshots: $(STAMP)  ## the README's screenshots of the lab (headless Chromium): docs/img/*.png
	$(PY) tools/screenshots.py --out docs/img

clean:
	rm -rf $(VENV) out .pytest_cache

# hydroarm — developer commands. `make demo` and `make test` work on a fresh machine.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
ONLY   ?=
OUT    ?= out

.PHONY: setup test test-long test-wallclock demo bench reproduce studies integration-docs urdf clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

# the end-to-end cases of 5-25 s each (signals through the CLI, figures, rig processes, Ray); CI runs them too
test-long: $(STAMP)
	$(PY) -m pytest -q -m long

# the tests that assert wall-clock budgets (left out of `make test`: a loaded machine fails them)
test-wallclock: $(STAMP)
	$(PY) -m pytest -q -m wallclock

demo: $(STAMP)
	$(VENV)/bin/hydroarm compare paper-sim-sine --out $(OUT)/paper-sim-sine

bench: $(STAMP)
	$(PY) benchmarks/run.py $(if $(ONLY),--only $(ONLY))

reproduce: $(STAMP)
	$(PY) tools/reproduce.py

studies: $(STAMP)
	$(PY) tools/studies.py --jobs $(or $(JOBS),2)

integration-docs: $(STAMP)
	$(PY) tools/integration_study.py figure
	$(PY) tools/integration_study.py table 20

urdf: $(STAMP)
	$(PY) -m hydroarm.urdf.generate

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info

# hydroarm — developer commands. `make demo` and `make test` work on a fresh machine.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
ONLY   ?=
OUT    ?= out

.PHONY: setup test test-wallclock demo bench reproduce urdf clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

# the tests that assert wall-clock budgets (left out of `make test`: a loaded machine fails them)
test-wallclock: $(STAMP)
	$(PY) -m pytest -q -m wallclock

demo: $(STAMP)
	$(VENV)/bin/hydroarm compare paper-sim-sine --out $(OUT)/paper-sim-sine

bench: $(STAMP)
	$(PY) benchmarks/run.py $(if $(ONLY),--only $(ONLY))

reproduce: $(STAMP)
	$(PY) tools/reproduce.py

urdf: $(STAMP)
	$(PY) -m hydroarm.urdf.generate

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info

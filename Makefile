# bfnn-cosim: `make demo` runs the paper scenario, `make test` the whole suite, `make bench` the benchmarks.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: demo test bench clean venv

venv: $(STAMP)

# Re-install when the project metadata changes (a stale .venv is rebuilt in place).
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(VENV)/bin/bfnn paper --out $(OUT)/paper

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q

# BENCH="imports arm_wall_pd" runs only those modules of benchmarks/
bench: $(STAMP)
	MPLBACKEND=Agg $(PY) benchmarks/run_all.py $(BENCH)

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info

# bfnn-cosim: `make demo` runs the paper scenario, `make test` the whole suite, `make bench` the benchmarks,
# `make docs` the documentation site.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test
DSTAMP := $(VENV)/.installed-docs
OUT    ?= out
JOBS   ?= 2
# the installer: uv (yours if it is on PATH, else one put into the venv), or pip when uv cannot be had
install = if [ -x $(VENV)/bin/uv ]; then $(VENV)/bin/uv pip install --quiet --python $(PY) $(1); \
          else $(PY) -m pip install --quiet $(1); fi

# Bytecode caches (in .venv and the gitignored __pycache__ folders) let every later interpreter start skip
# compiling the sources it imports; with PYTHONDONTWRITEBYTECODE set, each test subprocess would recompile
# numpy's, scipy's and CasADi's Python files.
unexport PYTHONDONTWRITEBYTECODE

.PHONY: demo test bench docs clean venv

venv: $(STAMP)

# An empty venv, then uv into it (seconds, where pip takes most of a minute); without uv, pip.
$(VENV)/bin/python:
	$(PYTHON) -m venv --without-pip $(VENV)
	@if command -v uv >/dev/null 2>&1; then ln -sf "$$(command -v uv)" $(VENV)/bin/uv; \
	elif $(PYTHON) -m pip --python $(PY) install --quiet uv; then :; \
	else echo "uv not available: installing with pip"; $(PY) -m ensurepip --upgrade --default-pip >/dev/null; fi

# The package and its dependencies (what make demo needs); re-installed when the project metadata changes.
$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(call install,-e .)
	touch $(STAMP)

# The test extras on top (make test).
$(TSTAMP): $(STAMP)
	$(call install,-e '.[test]')
	touch $(TSTAMP)

# The documentation extras (make docs).
$(DSTAMP): $(STAMP)
	$(call install,-e '.[docs]')
	touch $(DSTAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(VENV)/bin/bfnn paper --out $(OUT)/paper

# JOBS test processes (pytest-xdist; JOBS=0 runs in this process): the suite is mostly single-threaded
test: $(TSTAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q -n $(JOBS) --dist worksteal

# BENCH="imports arm_wall_pd" runs only those modules of benchmarks/
bench: $(TSTAMP)
	MPLBACKEND=Agg $(PY) benchmarks/run_all.py $(BENCH)

# The site in docs/_build/html: the guide, the API reference from the docstrings, the gallery executed;
# any warning fails the build
docs: $(DSTAMP)
	MPLBACKEND=Agg $(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html

# the differential test of the paths on FUZZ_N random diagrams; every disagreement becomes a script in out/fuzz
FUZZ_N ?= 2000
fuzz: $(TSTAMP)
	MPLBACKEND=Agg $(PY) tests/differential/fuzz.py --n $(FUZZ_N) --out $(OUT)/fuzz

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info docs/_build docs/api docs/auto_examples

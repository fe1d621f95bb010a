# Two commands: `make demo` (install + paper scenarios -> ./out) and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: demo test bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	touch $@

demo: $(VENV)/.installed
	$(VENV)/bin/flexspace warmup --jobs demo
	$(VENV)/bin/flexspace demo -o out

# The kernels first, on every core (a warm cache loads in seconds), then the suite on every core
test: $(VENV)/.installed
	$(VENV)/bin/flexspace warmup
	$(PY) -m pytest -q -n auto

bench: $(VENV)/.installed
	$(PY) -m pip install -q -e ".[bench]"
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) out

# Two commands: `make demo` (install + paper scenarios -> ./out) and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: demo test bench clean

# uv installs the same packages as pip, resolved the same way, in a third of the time (it downloads and
# unpacks in parallel): 29 s against 86 s on a fresh venv here. It is itself one wheel, taken by pip.
UV := $(VENV)/bin/uv pip install -q --python $(PY)

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q "uv>=0.9,<1"
	$(UV) -e ".[test]" || $(PY) -m pip install -q -e ".[test]"  # (pip if uv cannot reach the index)
	touch $@

demo: $(VENV)/.installed
	$(VENV)/bin/flexspace warmup --jobs demo
	$(VENV)/bin/flexspace demo -o out

# The kernels first, on every core (a warm cache loads in seconds), then the suite on every core
test: $(VENV)/.installed
	$(VENV)/bin/flexspace warmup
	$(PY) -m pytest -q -n auto

bench: $(VENV)/.installed
	$(PY) -m pip install -q "uv>=0.9,<1"  # (a .venv made before the Makefile used uv)
	$(UV) -e ".[bench]" || $(PY) -m pip install -q -e ".[bench]"
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) out

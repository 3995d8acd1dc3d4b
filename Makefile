# pinhop: developer entry points. Everything runs inside the project venv built from
# pyproject.toml, so a fresh clone needs nothing but python3 (3.11 preferred).

VENV := .venv
PY := $(VENV)/bin/python
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)

.PHONY: install install-dev demo test lint bench clean distclean

install: $(VENV)/.installed

# the core (pinhop) and, beside it, its visualisation (pinhop-viz, import name pinhop_viz)
$(VENV)/.installed: pyproject.toml viz/pyproject.toml hatch_build.py $(wildcard pinhop/sim/native/src/*) $(wildcard pinhop/native/src/*) pinhop/native/build.py pinhop/sim/native/layout.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e ".[test,mujoco,table,cluster]" -e viz
	touch $@

install-dev: $(VENV)/.installed-dev

$(VENV)/.installed-dev: $(VENV)/.installed pyproject.toml
	$(PY) -m pip install -e ".[dev]" -e viz
	touch $@

demo: $(VENV)/.installed
	$(PY) -m pinhop run steady --out out/steady

# pytest exits 5 when it collects no test; make treats that like any nonzero exit.
test: $(VENV)/.installed
	$(PY) -m pytest -q

lint: $(VENV)/.installed-dev
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy pinhop viz/pinhop_viz --ignore-missing-imports

bench: $(VENV)/.installed
	@set -e; for script in bench/*.py; do \
		[ -e "$$script" ] || { echo "no benchmarks in bench/"; exit 0; }; \
		echo "== $$script"; \
		$(PY) "$$script"; \
	done

clean:
	rm -rf build dist out .pytest_cache .ruff_cache .mypy_cache *.egg-info
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)

# Two commands do everything from a fresh clone (only Python >= 3.11 needed):
#   make demo   - the main job on its embedded default (simulated Myos when no hardware is present)
#   make test   - the whole test suite
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint bench accuracy ring clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -e '.[live,streams,report,dev,bench]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/armtrack demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench
	$(VENV)/bin/ruff format --check src tests bench

bench: $(STAMP)
	$(VENV)/bin/python bench/throughput.py

accuracy: $(STAMP)
	$(VENV)/bin/python -m bench.accuracy

ring: $(STAMP)
	$(VENV)/bin/pip install -e ".[bench,ring]"

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis

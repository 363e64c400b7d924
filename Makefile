# Two entry points for a newcomer: `make demo` and `make test` (see README).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip

.PHONY: demo test install install-demo install-test clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

# the engine and its CLI alone
install: $(VENV)/bin/python
	$(PIP) install --quiet -e .

# `guardian demo` is a GUARDIAN command: the learning extra
install-demo: $(VENV)/bin/python
	$(PIP) install --quiet -e ".[learning]"

install-test: $(VENV)/bin/python
	$(PIP) install --quiet -e ".[test]"

demo: install-demo
	$(VENV)/bin/guardian demo

test: install-test
	$(PY) -m pytest

clean:
	rm -rf $(VENV) build *.egg-info

# goanav: `make up` runs the system on its default scenario, `make test` runs the tests.
# Both create .venv and install the project into it when needed.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SCENARIO ?= deploy/scenarios/static30.yaml
ARGS ?=

.PHONY: install up test bench clean help
.PHONY: certs

help:
	@echo "make up      run router + all services on $(SCENARIO) (Ctrl-C stops all)"
	@echo "make test    run the test suite"
	@echo "make bench   run the benchmarks (figures printed, nothing asserted)"
	@echo "make install create .venv and install goanav[dev,bench]"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	touch $(STAMP)

install: $(STAMP)

up: $(STAMP)
	$(VENV)/bin/goanav up --scenario $(SCENARIO) --exit-on-done $(ARGS)

test: $(STAMP)
	$(PY) -m pytest $(ARGS)

bench: $(STAMP)
	$(PY) -m tests.bench $(ARGS)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

# The secure profile's test CA, certificates, passwords and Zenoh configs (deploy/secure/README.md).
# Existing files are kept; ARGS=--force makes everything anew.
certs: $(STAMP)
	$(PY) deploy/secure/secure.py certs --out deploy/secure/certs $(ARGS)

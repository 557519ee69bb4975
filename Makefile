# goanav: `make up` runs the system on its default scenario, `make test` runs the tests.
# Both create .venv and install the project into it when needed.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SCENARIO ?= deploy/scenarios/static30.yaml
ARGS ?=

.PHONY: install up test check bench results results-drive drive-runs table4 clean help
.PHONY: certs

help:
	@echo "make up      run router + all services on $(SCENARIO), lockstep at PACE=$(PACE) x the wall clock (Ctrl-C stops all)"
	@echo "make test    run the whole test suite (what CI runs)"
	@echo "make check   the quick suite for the edit loop: no slow, Zenoh or system tests"
	@echo "make bench   run the benchmarks (figures printed, nothing asserted)"
	@echo "make results regenerate docs/results.md: the paper's Tables 2 and 3 (RUNS=$(RUNS) runs each)"
	@echo "make results-drive  the same scenarios with DRIVE=$(DRIVE) beside holonomic (RUNS=N): DRIVE_MD"
	@echo "make table4  FAMILIES=\"a.yaml ...\": every planner x family, tracked and true perception"
	@echo "make install create .venv and install goanav[dev,bench]"
	@echo "make certs   the secure profile's test CA, certificates and configs (ARGS=--force: anew)"
	@echo "make clean   remove .venv and build files"
	@echo "make help    this list"
	@echo "Variables: SCENARIO=FILE  PACE=X (make up)  TEST_JOBS=N (test, check; 0: one process)  ARGS="extra flags"  RUNS=N (results)  DRIVES="unicycle" (results)  DRIVE=NAME (results-drive)"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(VENV)/bin/goanav warm --quiet
	touch $(STAMP)

install: $(STAMP)

# lockstep paced to the wall clock: live-looking and reproducible (PACE=0: as fast as possible)
PACE ?= 1
up: $(STAMP)
	$(VENV)/bin/goanav up --scenario $(SCENARIO) --pace $(PACE) --exit-on-done $(ARGS)

# the suite in TEST_JOBS worker processes (pytest-xdist; a file's tests stay together);
# TEST_JOBS=0 runs it in this one process. A test whose worker died of a native crash
# (no Python traceback) is rerun once alone, its dump printed: tests/crashes.py
TEST_JOBS ?= 2
TEST_REPORT = .pytest-crash/junit.xml
test: $(STAMP)
	$(VENV)/bin/goanav warm --quiet
	@rm -f $(TEST_REPORT)
	$(PY) -m pytest -n $(TEST_JOBS) --dist loadfile --junitxml=$(TEST_REPORT) $(ARGS) \
		|| $(PY) -m tests.crashes $(TEST_REPORT)

check: $(STAMP)
	$(VENV)/bin/goanav warm --quiet
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "not slow and not zenoh" --ignore=tests/system $(ARGS)

bench: $(STAMP)
	$(PY) -m tests.bench $(ARGS)

# The paper's Table 2 (its five scenarios x GOA) and Table 3 (comparison.yaml x every
# registered planner), RUNS seeded runs each, into RESULTS_OUT and RESULTS_MD.
RUNS ?= 50
RESULTS_OUT ?= out/results
RESULTS_MD ?= docs/results.md
# ARGS as the reports quote the command that made them
QARGS = $(if $(ARGS), ARGS=\"$(ARGS)\")
TABLE2 := static30 dynamic45 dynamic-target dynamic-target-static30 mixed20-15
results: $(STAMP)
	$(VENV)/bin/goanav bench --scenario $(TABLE2:%=deploy/scenarios/%.yaml) --planner goa \
		--runs $(RUNS) --out $(RESULTS_OUT)/table2 $(BENCH_WHERE) $(ARGS)
	$(VENV)/bin/goanav bench --scenario deploy/scenarios/comparison.yaml --planner all \
		--runs $(RUNS) --out $(RESULTS_OUT)/table3 $(BENCH_WHERE) $(ARGS)
	$(foreach d,$(DRIVES),rm -rf $(RESULTS_OUT)/$(d);) # a drive's runs resume: never an earlier run's
	$(if $(DRIVES),$(MAKE) drive-runs RUNS=$(RUNS) ARGS="$(ARGS)")
	$(PY) -m services.evaluation.report --table2 $(RESULTS_OUT)/table2 --table3 $(RESULTS_OUT)/table3 \
		$(foreach d,$(DRIVES),--drive $(d)=$(RESULTS_OUT)/$(d)) \
		--out $(RESULTS_MD) --figures $(dir $(RESULTS_MD))img/results --command "make results RUNS=$(RUNS)$(QARGS)"
	$(if $(FAMILIES),$(MAKE) table4 RUNS=$(RUNS) FAMILIES="$(FAMILIES)" ARGS="$(ARGS)")

# The same Table 2 and Table 3 runs with the robot's drive rewritten when the scenario is
# loaded (goanav bench --drive NAME), beside the holonomic ones: `make results` runs them for
# every drive in DRIVES (DRIVES= skips them) and docs/results.md gains a section per drive;
# `make results-drive DRIVE=unicycle` runs one drive and its holonomic baseline (both with
# --resume) and writes only DRIVE_MD.
DRIVES ?= unicycle
DRIVE ?= unicycle
DRIVE_MD ?= $(RESULTS_OUT)/drive-$(DRIVE).md
drive-runs: $(STAMP)
	$(foreach d,$(or $(DRIVES),$(DRIVE)),\
	$(VENV)/bin/goanav bench --scenario $(TABLE2:%=deploy/scenarios/%.yaml) --planner goa --drive $(d) \
		--runs $(RUNS) --resume --out $(RESULTS_OUT)/$(d)/table2 $(BENCH_WHERE) $(ARGS) && \
	$(VENV)/bin/goanav bench --scenario deploy/scenarios/comparison.yaml --planner all --drive $(d) \
		--runs $(RUNS) --resume --out $(RESULTS_OUT)/$(d)/table3 $(BENCH_WHERE) $(ARGS) && ) true
results-drive: $(STAMP)
	$(VENV)/bin/goanav bench --scenario $(TABLE2:%=deploy/scenarios/%.yaml) --planner goa \
		--runs $(RUNS) --resume --out $(RESULTS_OUT)/table2 $(BENCH_WHERE) $(ARGS)
	$(VENV)/bin/goanav bench --scenario deploy/scenarios/comparison.yaml --planner all \
		--runs $(RUNS) --resume --out $(RESULTS_OUT)/table3 $(BENCH_WHERE) $(ARGS)
	$(MAKE) drive-runs DRIVES=$(DRIVE) RUNS=$(RUNS) ARGS="$(ARGS)"
	$(PY) -m services.evaluation.report --table2 $(RESULTS_OUT)/table2 --table3 $(RESULTS_OUT)/table3 \
		--drive $(DRIVE)=$(RESULTS_OUT)/$(DRIVE) --drive-only --out $(DRIVE_MD) --figures $(dir $(DRIVE_MD))img \
		--command "make results-drive DRIVE=$(DRIVE) RUNS=$(RUNS)$(QARGS)"

# Table 4: every registered planner on every scenario family in FAMILIES (scenario files),
# RUNS seeds, with the tracker's perception and with true perception (evaluation only),
# side by side with the failures split into tracker- and planner-caused (docs/evaluation.md).
# `make results FAMILIES=...` runs it too. CLUSTER=tcp://HOST:PORT runs the episodes on Dask.
FAMILIES ?=
TABLE4_MD ?= docs/table4.md
CLUSTER ?=
BENCH_WHERE = $(if $(CLUSTER),--cluster $(CLUSTER))
table4: $(STAMP)
	@test -n "$(FAMILIES)" || { echo 'make table4: give FAMILIES="deploy/scenarios/A.yaml ..."'; exit 2; }
	$(VENV)/bin/goanav bench --scenario $(FAMILIES) --planner all --runs $(RUNS) --resume \
		--out $(RESULTS_OUT)/table4/tracked $(BENCH_WHERE) $(ARGS)
	$(VENV)/bin/goanav bench --scenario $(FAMILIES) --planner all --runs $(RUNS) --resume \
		--perception truth --out $(RESULTS_OUT)/table4/truth $(BENCH_WHERE) $(ARGS)
	$(PY) -m services.evaluation.table4 --tracked $(RESULTS_OUT)/table4/tracked \
		--truth $(RESULTS_OUT)/table4/truth --out $(TABLE4_MD) \
		--figures $(dir $(TABLE4_MD))img/table4 --command "make table4 RUNS=$(RUNS) FAMILIES=\"$(FAMILIES)\"$(QARGS)"

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

# The secure profile's test CA, certificates, passwords and Zenoh configs (deploy/secure/README.md).
# Existing files are kept; ARGS=--force makes everything anew.
certs: $(STAMP)
	$(PY) deploy/secure/secure.py certs --out deploy/secure/certs $(ARGS)

# collab_uav: `make demo` flies the paper's mission, `make test` runs the test suite.
# Both create .venv on first use and install everything; a second call with nothing changed
# skips the install (the stamp file depends on requirements.txt and the package metadata).

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PACKAGES := src/collab_uav_common src/collab_uav_control src/collab_uav_estimation \
            src/collab_uav_sim src/ardrone_bridge src/collab_uav_emulator src/collab_uav_tools
METADATA := $(foreach p,$(PACKAGES),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml)

# Every ROS 2 process started from here stays on this machine and on a private domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: install demo test bench gains fuzz clean help

help:
	@echo "make demo   - fly the paper's step experiments in simulation and print the report"
	@echo "make test   - run the whole test suite"
	@echo "make bench  - run the benchmarks and write bench/results.json"
	@echo "make gains  - print the LQR gains next to the paper's Tables 3 and 4"
	@echo "make fuzz   - fuzz the AR.Drone codecs with atheris (FUZZ_SECONDS per target, 600)"

$(VPY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): requirements.txt $(METADATA) | $(VPY)
	$(VPY) -m pip install --disable-pip-version-check -q -r requirements.txt
	$(VPY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
	    $(foreach p,$(PACKAGES),-e $(p))
	@touch $@

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/collab-uav demo

gains: $(STAMP)
	$(VENV)/bin/collab-uav gains

test: $(STAMP)
	$(VPY) -m pytest

bench: $(STAMP)
	$(VPY) -m bench

# Coverage-guided fuzzing of navdata, AT and PaVE parsing (reliability case 4; the nightly job).
# Corpora and crash inputs go to build/fuzz/<target>/ (ignored by git), never the repository root.
FUZZ_SECONDS ?= 600
FUZZ_DIR := build/fuzz
fuzz: $(STAMP)
	$(VPY) -m pip install --disable-pip-version-check -q -r requirements-fuzz.txt
	@for target in navdata at pave; do \
	    mkdir -p $(FUZZ_DIR)/$$target && \
	    $(VPY) tests/fuzz/fuzz_codecs.py $$target $(FUZZ_DIR)/$$target/corpus \
	        --seconds $(FUZZ_SECONDS) --artifacts $(FUZZ_DIR)/$$target || exit 1; \
	done

clean:
	rm -rf $(VENV) build install log .pytest_cache

# Top-level entry points. A new user needs two: `make sil` (the main job) and `make test`.
# Both set up everything on first use: system packages (scripts/install-system-deps.sh),
# the virtual environment in .venv with the host package and its test extras, the firmware.

SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
AFSMC := $(VENV)/bin/afsmc
BUILD := build
OUT   ?= results

# Fragments add their build outputs to FIRMWARE_TARGETS and their benchmarks to BENCH_TARGETS.
FIRMWARE_TARGETS :=
BENCH_TARGETS :=

.PHONY: all firmware test sil paper sysdeps venv clean distclean bench
all: firmware

include protocol/protocol.mk
# the shared source lists first (firmware/sources.mk), then every fragment
include firmware/sources.mk
-include $(filter-out firmware/sources.mk,$(wildcard firmware/*.mk))

SYSDEPS_STAMP := $(BUILD)/.sysdeps
VENV_STAMP := $(VENV)/.installed

sysdeps: $(SYSDEPS_STAMP)
$(SYSDEPS_STAMP): scripts/install-system-deps.sh
	@bash scripts/install-system-deps.sh
	@mkdir -p $(BUILD) && touch $@

venv: $(VENV_STAMP)
$(VENV_STAMP): host/pyproject.toml $(SYSDEPS_STAMP)
	@test -x $(VENV)/bin/pip || python3 -m venv --clear $(VENV)
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -m pip install -q -e 'host[test,vm]'
	@touch $@

firmware: $(SYSDEPS_STAMP) $(FIRMWARE_TARGETS)

# -rs: every skipped test prints its reason in the summary.
test: venv firmware
	$(PY) -m pytest -rs tests

# `make sil TRANSPORT=NAME` runs the target sil-NAME that a fragment defines
# (firmware/mavlink.mk: sil-mavlink); without TRANSPORT, vcan (firmware/board.mk: sil-vcan).
sil: venv firmware
	@$(MAKE) --no-print-directory sil-$(or $(TRANSPORT),vcan)

paper: venv
	$(AFSMC) paper --out $(OUT)/paper

bench: venv firmware $(BENCH_TARGETS)

clean:
	rm -rf $(BUILD)

distclean: clean
	rm -rf $(VENV) $(OUT)

# mutate.mk - `make mutate`: mutation testing as a benchmark (issue 16), not part of `make
# test`. Prints the mutation score per module as JSON:
#   firmware/core, firmware/board,                  tools/mutate_c.py (operator mutations,
#   firmware/io, firmware/mavlink                    rebuild, the module's tests with -x)
#   host/afsmc                                       tools/mutate_host.py (cosmic-ray)
# Everything runs in a copy of the repository (build/mutate/tree); the report with every
# survivor is build/mutate/report.json. Survivors reviewed as equivalent or accepted are
# listed with the reason in tools/mutate_accepted.json. About 35 min on 2 cores (measured
# 35 min 15 s whole, 2026-12-16, shared machine at load 2-3).
# MUTATE_ARGS is passed to tools/mutate.py (e.g. MUTATE_ARGS="--only core").

MUTATE_STAMP := $(VENV)/.mutate-installed
MUTATE_ARGS ?=

$(MUTATE_STAMP): host/pyproject.toml $(VENV)/.installed
	@$(PY) -m pip install -q -e 'host[test,vm,mutate]'
	@touch $@

.PHONY: mutate
mutate: $(MUTATE_STAMP) firmware
	@$(PY) tools/mutate.py $(MUTATE_ARGS)

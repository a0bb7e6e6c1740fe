# campaign.mk - the campaign engine (issue 14): its host-side C kernel and its benchmark.
#
# build/host/libafsmc_campaign.so is the batch engine's inner loop (host/afsmc/campaign/
# kernel.c): the plant's RK4, the float reference and the firmware's input words for N runs,
# one call per chunk of control steps, with the firmware core compiled in. Not firmware. It
# must round every double exactly as Python does: -ffp-contract=off (no FMA contraction), no
# -ffast-math, no -march (SSE2 doubles; kernel.c's AVX2 clone has no FMA either).
#
# `make bench-campaign` prints the wall time and aggregate real-time factor of 1000 runs of
# 100 s, fixed and float, on a local Dask cluster of one worker per core.
# BENCH_CAMPAIGN_ARGS="--runs 200" for a shorter one.
CAMPAIGN_KERNEL_SO := $(BUILD)/host/libafsmc_campaign.so
CAMPAIGN_KERNEL_CFLAGS := -std=c99 -O3 -g -fPIC -ffp-contract=off -fno-fast-math \
	-fno-unsafe-math-optimizations -frounding-math -Wall -Wextra -Wpedantic -Wconversion \
	-Wshadow -Wdouble-promotion -Werror -fvisibility=hidden -Ifirmware/include -Ifirmware

# kernel.c includes the core's sources (firmware/core/fixed.c, afsmc.c, afsmc_config.c:
# integer code, the same words whatever the optimisation), so that afsmc_step inlines into
# its loop.
$(CAMPAIGN_KERNEL_SO): host/afsmc/campaign/kernel.c $(FW_CORE_SRC) $(FW_CORE_HDR) \
		$(wildcard firmware/include/afsmc/*.h) firmware/campaign.mk
	@mkdir -p $(@D)
	$(CC_HOST) $(CAMPAIGN_KERNEL_CFLAGS) -shared $< -o $@ -lm
FIRMWARE_TARGETS += $(CAMPAIGN_KERNEL_SO)

.PHONY: bench-campaign
bench-campaign: $(VENV)/.installed $(BUILD)/host/libafsmc.so $(CAMPAIGN_KERNEL_SO)
	@$(PY) -m afsmc.bench.campaign_bench --json $(BUILD)/bench-campaign.json $(BENCH_CAMPAIGN_ARGS)
BENCH_TARGETS += bench-campaign

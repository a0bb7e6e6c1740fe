# campaign.mk - the campaign engine's benchmark (issue 14): `make bench-campaign` prints the
# wall time and aggregate real-time factor of 1000 runs of 100 s, fixed and float, on a local
# Dask cluster of one worker per core. BENCH_CAMPAIGN_ARGS="--runs 200" for a shorter one.
.PHONY: bench-campaign
bench-campaign: $(VENV)/.installed $(BUILD)/host/libafsmc.so
	@$(PY) -m afsmc.bench.campaign_bench --json $(BUILD)/bench-campaign.json $(BENCH_CAMPAIGN_ARGS)
BENCH_TARGETS += bench-campaign

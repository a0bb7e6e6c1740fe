# Cortex-M images of the AFSMC core (issue 3, items 2, 3, 5), included by the top Makefile.
#
#   build/<target>/golden_runner.elf   golden-vector runner (firmware/mcu/runner.c + the core)
#   build/<target>/size.json           size report + the link checks (check_image.py); a
#                                      failed check (float helper, heap, FPU instruction,
#                                      64-bit division reachable from afsmc_step) fails make
#   build/host/golden_runner           the same runner built for the host (expected outputs)
#   build/mcu-size.txt, make mcu-size  the size report of every target
#   make bench-mcu                     instructions per step under QEMU, sizes: JSON on stdout
#
# Targets: cortex-m0plus runs on QEMU's microbit (a Cortex-M0: the same ARMv6-M instruction
# set), cortex-m3 on mps2-an385, cortex-m4 on mps2-an386 (built soft-float: the FPU stays off).

MCU_TARGETS := cortex-m0plus cortex-m3 cortex-m4
MCU_DIR := firmware/mcu
MCU_CC := arm-none-eabi-gcc
MCU_NM := arm-none-eabi-nm
MCU_OBJDUMP := arm-none-eabi-objdump
MCU_HOST_CC ?= cc

MCU_ARCH_cortex-m0plus := -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft
MCU_ARCH_cortex-m3 := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
MCU_ARCH_cortex-m4 := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
MCU_LDS_cortex-m0plus := mem_microbit.ld
MCU_LDS_cortex-m3 := mem_mps2.ld
MCU_LDS_cortex-m4 := mem_mps2.ld

MCU_WARN := -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wundef \
            -Wdouble-promotion -Wcast-align -Werror
# -fno-schedule-insns: gcc's first scheduling pass (before register allocation, on by default
# for ARM at -O2) lengthens live ranges and costs spills in afsmc_step on ARMv7-M: without it
# M4 250.7 -> 242.8, M3 257.4 -> 242.8 instructions a step (mean; max 325 -> 315, 329 -> 315),
# flash -60 B; M0+ unchanged (ARMv6-M does not run that pass). See RANGES.md, cost.
MCU_OPT ?= -O2 -fno-schedule-insns
# Added for the core on one target only (after MCU_OPT). ARMv6-M (Cortex-M0+: 8 low registers
# for most instructions, 2-address MULS, 64-bit values in register pairs): gcc's register
# renaming after allocation (-frename-registers) removes copies, no temporary expression
# replacement (-fno-tree-ter), no reassociation (-fno-tree-reassoc) and no partial redundancy
# elimination (-fno-tree-pre) keep fewer values live across the products, and the priority
# colouring (-fira-algorithm=priority) spills less: afsmc_step 902.4 -> 843.0 instructions a
# step (mean, paper run; the code of then), 821.2 -> 815.8 with -fno-tree-pre (the final
# code). Each measured alone and together in RANGES.md, cost; M3/M4 keep MCU_OPT alone.
MCU_CORE_OPT_cortex-m0plus ?= -frename-registers -fno-tree-ter -fno-tree-reassoc -fno-tree-pre \
                              -fira-algorithm=priority
# The configure-time half of the core (afsmc_config.c: afsmc_configure, afsmc_reset) runs once,
# before the first step: built for size, -Os (793 B of configure-time code on M4 against 977 B
# at MCU_OPT; controller flash 2040 B, RANGES.md, cost). With MCU_UNITY=1 the core is one
# translation unit at MCU_OPT throughout.
MCU_CONFIG_OPT ?= -Os
MCU_CFLAGS_BASE := -std=c99 -ffreestanding -fno-builtin -fno-tree-loop-distribute-patterns \
              -g -ffunction-sections -fdata-sections -fstack-usage $(MCU_WARN) \
              -Ifirmware/include -I$(MCU_DIR)
MCU_CFLAGS := $(MCU_CFLAGS_BASE) $(MCU_OPT)
MCU_LDFLAGS := -nostdlib -nostartfiles -Wl,--gc-sections -L$(MCU_DIR)

# afsmc_batch.c (afsmc_step_n, host campaigns) is not part of the board: not in the images.
MCU_CORE_SRCS := $(filter-out firmware/core/afsmc_batch.c,$(wildcard firmware/core/*.c))
# MCU_UNITY=1 compiles the core as one translation unit (a generated file that #includes every
# firmware/core/*.c), so gcc can inline the fx_* helpers into afsmc_step: fewer instructions,
# more flash. Default 0: one object per core source, as the host build does.
MCU_UNITY ?= 0
MCU_SUPPORT_SRCS := $(addprefix $(MCU_DIR)/,startup.c semihost.c io_semihost.c runner.c)
MCU_HEADERS := $(wildcard firmware/include/afsmc/*.h) $(FW_CORE_HDR) $(wildcard $(MCU_DIR)/*.h)
# Controller entry points the runner calls; afsmc_step is the one that must stay division-free.
MCU_STEP_FN := afsmc_step
MCU_API_FNS := afsmc_configure,afsmc_reset

MCU_ELVES := $(foreach t,$(MCU_TARGETS),$(BUILD)/$(t)/golden_runner.elf)
MCU_SIZES := $(foreach t,$(MCU_TARGETS),$(BUILD)/$(t)/size.json)
MCU_HOST_RUNNER := $(BUILD)/host/golden_runner

ifeq ($(MCU_UNITY),1)
MCU_CORE_OBJS = $(BUILD)/$(1)/core/afsmc_unity.o
else
MCU_CORE_OBJS = $(patsubst firmware/core/%.c,$(BUILD)/$(1)/core/%.o,$(MCU_CORE_SRCS))
endif

define MCU_TARGET_RULES
$(BUILD)/$(1)/mcu-flags.txt: FORCE
	@mkdir -p $$(@D)
	@echo '$(MCU_OPT) $(MCU_CORE_OPT_$(1)) config=$(MCU_CONFIG_OPT) unity=$(MCU_UNITY)' | cmp -s - $$@ || \
	  echo '$(MCU_OPT) $(MCU_CORE_OPT_$(1)) config=$(MCU_CONFIG_OPT) unity=$(MCU_UNITY)' > $$@

$(BUILD)/$(1)/core/%.o: firmware/core/%.c $(MCU_HEADERS) firmware/mcu.mk $(BUILD)/$(1)/mcu-flags.txt
	@mkdir -p $$(@D)
	$(MCU_CC) $(MCU_ARCH_$(1)) $(MCU_CFLAGS) $(MCU_CORE_OPT_$(1)) -c $$< -o $$@

$(BUILD)/$(1)/core/afsmc_config.o: firmware/core/afsmc_config.c $(MCU_HEADERS) firmware/mcu.mk $(BUILD)/$(1)/mcu-flags.txt
	@mkdir -p $$(@D)
	$(MCU_CC) $(MCU_ARCH_$(1)) $(MCU_CFLAGS_BASE) $(MCU_CONFIG_OPT) -c $$< -o $$@

$(BUILD)/$(1)/core/afsmc_unity.o: $(MCU_CORE_SRCS) $(MCU_HEADERS) firmware/mcu.mk $(BUILD)/$(1)/mcu-flags.txt
	@mkdir -p $$(@D)
	printf '#include "%s"\n' $(abspath $(MCU_CORE_SRCS)) > $$(@:.o=.c)
	$(MCU_CC) $(MCU_ARCH_$(1)) $(MCU_CFLAGS) $(MCU_CORE_OPT_$(1)) -c $$(@:.o=.c) -o $$@

$(BUILD)/$(1)/mcu/%.o: $(MCU_DIR)/%.c $(MCU_HEADERS) firmware/mcu.mk $(BUILD)/$(1)/mcu-flags.txt
	@mkdir -p $$(@D)
	$(MCU_CC) $(MCU_ARCH_$(1)) $(MCU_CFLAGS) -c $$< -o $$@

$(BUILD)/$(1)/golden_runner.elf: $(call MCU_CORE_OBJS,$(1)) \
		$(patsubst $(MCU_DIR)/%.c,$(BUILD)/$(1)/mcu/%.o,$(MCU_SUPPORT_SRCS)) \
		$(MCU_DIR)/sections.ld $(MCU_DIR)/$(MCU_LDS_$(1)) $(BUILD)/$(1)/mcu-flags.txt
	$(MCU_CC) $(MCU_ARCH_$(1)) $(MCU_LDFLAGS) -T $(MCU_LDS_$(1)) -Wl,-Map=$$(@:.elf=.map) \
		$$(filter %.o,$$^) -lgcc -o $$@

$(BUILD)/$(1)/size.json: $(BUILD)/$(1)/golden_runner.elf $(MCU_DIR)/check_image.py
	python3 $(MCU_DIR)/check_image.py $$< --target $(1) --step $(MCU_STEP_FN) --api $(MCU_API_FNS) \
		--state-symbol afsmc_golden_state --config-symbol afsmc_golden_config \
		--su $(patsubst %.o,%.su,$(call MCU_CORE_OBJS,$(1))) --nm $(MCU_NM) --objdump $(MCU_OBJDUMP) --json $$@.tmp
	@mv $$@.tmp $$@
endef
$(foreach t,$(MCU_TARGETS),$(eval $(call MCU_TARGET_RULES,$(t))))

# Host build of the same runner: the expected outputs of the golden vectors.
MCU_HOST_CFLAGS := -std=c99 -O2 -g $(MCU_WARN) -Ifirmware/include -I$(MCU_DIR)
$(MCU_HOST_RUNNER): $(MCU_CORE_SRCS) $(MCU_DIR)/runner.c $(MCU_DIR)/io_host.c $(MCU_HEADERS) firmware/mcu.mk
	@mkdir -p $(@D)
	$(MCU_HOST_CC) $(MCU_HOST_CFLAGS) $(filter %.c,$^) -o $@

# The same runner with the code paths the host build does not take, for the stored outputs
# (tests/test_golden_outputs.py) without an emulator: -mul16, ARMv6-M's 16x16 products
# (fixed.h FX_MUL16); -nognu, the core's non-GNU fallbacks (AFSMC_RARE, AFSMC_NOINLINE),
# which no compiler of this project takes otherwise.
# (The core alone is compiled without __GNUC__: the C library's headers need it.)
MCU_HOST_VARIANTS := $(BUILD)/host/golden_runner-mul16 $(BUILD)/host/golden_runner-nognu
$(BUILD)/host/golden_runner-mul16: MCU_VARIANT_FLAGS := -DFX_MUL16=1
$(BUILD)/host/golden_runner-nognu: MCU_VARIANT_FLAGS := -U__GNUC__
$(MCU_HOST_VARIANTS): $(MCU_CORE_SRCS) $(MCU_DIR)/runner.c $(MCU_DIR)/io_host.c $(MCU_HEADERS) firmware/mcu.mk
	@rm -rf $@.objs && mkdir -p $@.objs
	$(foreach c,$(MCU_CORE_SRCS),$(MCU_HOST_CC) $(MCU_HOST_CFLAGS) $(MCU_VARIANT_FLAGS) -c $(c) \
		-o $@.objs/$(notdir $(c:.c=.o)) &&) true
	$(MCU_HOST_CC) $(MCU_HOST_CFLAGS) $@.objs/*.o $(MCU_DIR)/runner.c $(MCU_DIR)/io_host.c -o $@

# The size report of all targets in one file (table, then JSON).
$(BUILD)/mcu-size.txt: $(MCU_SIZES) $(MCU_DIR)/size_report.py
	python3 $(MCU_DIR)/size_report.py $(MCU_SIZES) > $@
	$(PIL_SIZE_CMD)

FIRMWARE_TARGETS += $(MCU_ELVES) $(MCU_SIZES) $(BUILD)/mcu-size.txt $(MCU_HOST_RUNNER) $(MCU_HOST_VARIANTS)
BENCH_TARGETS += bench-mcu

.PHONY: mcu mcu-size mcu-golden bench-mcu FORCE
FORCE:
mcu: $(MCU_ELVES) $(MCU_SIZES) $(BUILD)/mcu-size.txt $(MCU_HOST_RUNNER)

mcu-size: $(BUILD)/mcu-size.txt
	@cat $<

# Golden vectors (host/afsmc/golden.py): input files and the host's expected outputs.
mcu-golden: $(VENV)/.installed $(MCU_HOST_RUNNER)
	$(PY) -m afsmc.golden --out $(BUILD)/golden --host-runner $(MCU_HOST_RUNNER)

# stdout carries only the JSON: the build's own output goes to stderr.
bench-mcu: $(VENV)/.installed
	@$(MAKE) --no-print-directory -s $(MCU_ELVES) $(MCU_SIZES) $(MCU_HOST_RUNNER) $(IO_MCU_JSON) >&2
	@$(PY) -m afsmc.golden --out $(BUILD)/golden --host-runner $(MCU_HOST_RUNNER) --quiet
	@python3 $(MCU_DIR)/bench.py --build $(BUILD) --vectors $(BUILD)/golden/bench-paper-uncertain.vec \
		--vectors $(BUILD)/golden/bench-edge.vec --details $(BUILD)/bench-mcu.json $(MCU_TARGETS)

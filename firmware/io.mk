# io.mk - the board's sensor-mode modules (issue 11), each in its own folder, built like the
# core: freestanding C99, no float, no heap. Included by the top Makefile (any order: every
# prerequisite below names its files).
#
#   firmware/sensor/ms5837.c       MS5837-30BA (Bar30) compensation, PROM CRC-4, depth
#   firmware/sensor/sensor_health.c the depth sensor's plausibility and liveness checks
#   firmware/estimator/depth_est.c alpha-beta depth / depth-rate estimator
#   firmware/thrust/thrust_map.c   force -> ESC pulse width through the inverse thrust curve
#
#   build/host/libafsmc_io.so        the three modules + the core's fixed.c, for ctypes tests
#   build/host/tests/test_<module>   C unit tests (firmware/tests/test_{ms5837,depth_est,
#                                    thrust_map}.c), normal and -fsanitize=undefined,address
#   build/<t>/io_selftest.elf/.json  Cortex-M4 and M0+ self-test images (firmware/mcu/
#                                    io_selftest.c); the .json is check_image.py's report (no
#                                    float helper, no heap, no FPU instruction, no 64-bit
#                                    division reachable from the per-step functions)
#   make io-mcu                      runs both images under QEMU

IO_SRC  := $(FW_IO_SRC)
IO_HDR  := $(FW_IO_HDR) \
           $(wildcard firmware/include/afsmc/*.h)
IO_INC  := -Ifirmware/include $(FW_IO_INC)
IO_CORE := firmware/core/fixed.c
# the controller, beside the modules in the self-test images (firmware/sources.mk)
IO_CTRL := $(filter-out $(IO_CORE),$(FW_CORE_SRC))
IO_WARN := -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wundef -Werror
IO_SO   := $(BUILD)/host/libafsmc_io.so
IO_TESTS := test_ms5837 test_depth_est test_thrust_map
IO_SAN  := -fsanitize=undefined,address -fno-sanitize-recover=all -fno-omit-frame-pointer

$(IO_SO): $(IO_SRC) $(IO_CORE) $(IO_HDR) firmware/io.mk
	@mkdir -p $(@D)
	$(CC) -std=c99 -ffreestanding $(IO_WARN) -O2 -g -fPIC -shared $(IO_INC) -o $@ $(IO_SRC) $(IO_CORE)

# explicit rules: they take precedence over core.mk's pattern rule for build/host/tests/%
define IO_TEST_RULES
$(BUILD)/host/tests/$(1): firmware/tests/$(1).c $(IO_SRC) $(IO_CORE) $(IO_HDR) firmware/tests/ctest.h firmware/io.mk
	@mkdir -p $$(@D)
	$(CC) -std=c99 $(IO_WARN) -O1 -g $(IO_INC) $$< $(IO_SRC) $(IO_CORE) -o $$@
$(BUILD)/host/tests/$(1)-san: firmware/tests/$(1).c $(IO_SRC) $(IO_CORE) $(IO_HDR) firmware/tests/ctest.h firmware/io.mk
	@mkdir -p $$(@D)
	$(CC) -std=c99 $(IO_WARN) -O1 -g $(IO_SAN) $(IO_INC) $$< $(IO_SRC) $(IO_CORE) -o $$@
endef
$(foreach t,$(IO_TESTS),$(eval $(call IO_TEST_RULES,$(t))))

IO_TEST_BINS := $(foreach t,$(IO_TESTS),$(BUILD)/host/tests/$(t) $(BUILD)/host/tests/$(t)-san)

# ---- Cortex-M images -------------------------------------------------------------------
IO_MCU_TARGETS := cortex-m4 cortex-m0plus
IO_MCU_ARCH_cortex-m4 := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
IO_MCU_ARCH_cortex-m0plus := -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft
IO_MCU_LDS_cortex-m4 := mem_mps2.ld
IO_MCU_LDS_cortex-m0plus := mem_microbit.ld
IO_MCU_QEMU_cortex-m4 := mps2-an386
IO_MCU_QEMU_cortex-m0plus := microbit
IO_MCU_CFLAGS := -std=c99 -Wpedantic -ffreestanding -fno-builtin -O2 -g -ffunction-sections \
                 -fdata-sections -fstack-usage $(IO_WARN) -Wdouble-promotion -Wcast-align \
                 $(IO_INC) -Ifirmware/mcu
IO_MCU_SRC := $(IO_SRC) $(IO_CORE) $(IO_CTRL) firmware/mcu/io_selftest.c firmware/mcu/startup.c firmware/mcu/semihost.c
# the per-step functions: none may reach a 64-bit division (check_image.py --step, one each)
IO_MCU_STEPS := ms5837_compensate ms5837_depth_um sh_check sh_lost est_step thr_map

define IO_MCU_RULES
IO_MCU_OBJ_$(1) := $$(patsubst firmware/%.c,$(BUILD)/$(1)/io/%.o,$(IO_MCU_SRC))
$(BUILD)/$(1)/io/%.o: firmware/%.c $(IO_HDR) $(FW_CORE_HDR) firmware/io.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(IO_MCU_ARCH_$(1)) $(IO_MCU_CFLAGS) $$(IO_MCU_OPT_FOR) -c $$< -o $$@
# the controller's configure-time half for size, as in the other MCU images (mcu.mk)
$(BUILD)/$(1)/io/core/afsmc_config.o: IO_MCU_OPT_FOR := -Os
$(BUILD)/$(1)/io_selftest.elf: $$(IO_MCU_OBJ_$(1)) firmware/mcu/sections.ld firmware/mcu/$(IO_MCU_LDS_$(1))
	arm-none-eabi-gcc $(IO_MCU_ARCH_$(1)) -nostdlib -nostartfiles -Wl,--gc-sections -Lfirmware/mcu \
	  -T $(IO_MCU_LDS_$(1)) -Wl,-Map=$$(@:.elf=.map) $$(filter %.o,$$^) -lgcc -o $$@
$(BUILD)/$(1)/io_selftest.json: $(BUILD)/$(1)/io_selftest.elf firmware/mcu/check_image.py
	@set -e; for f in $(IO_MCU_STEPS); do \
	  python3 firmware/mcu/check_image.py $$< --target $(1) --step $$$$f \
	    --api ms5837_prom_check,ms5837_depth_configure,sh_reset,est_configure,thr_configure \
	    --state-symbol io_selftest_state \
	    --su $$(patsubst %.o,%.su,$$(filter %/sensor/ms5837.o %/sensor/sensor_health.o %/estimator/depth_est.o %/thrust/thrust_map.o %/core/fixed.o,$$(IO_MCU_OBJ_$(1)))) \
	    --json $$@.$$$$f.tmp >/dev/null; done
	@mv $$@.est_step.tmp $$@ && rm -f $$@.*.tmp
endef
$(foreach t,$(IO_MCU_TARGETS),$(eval $(call IO_MCU_RULES,$(t))))

IO_MCU_JSON := $(foreach t,$(IO_MCU_TARGETS),$(BUILD)/$(t)/io_selftest.json)

.PHONY: io io-tests io-mcu
io: $(IO_SO) $(IO_TEST_BINS)
io-tests: $(IO_TEST_BINS)
	@set -e; for t in $(IO_TEST_BINS); do $$t | tail -1; done
io-mcu: $(IO_MCU_JSON)
	@$(foreach t,$(IO_MCU_TARGETS),echo "== $(t) ($(IO_MCU_QEMU_$(t)))" && \
	  timeout 60 qemu-system-arm -M $(IO_MCU_QEMU_$(t)) -nographic -monitor none -serial none \
	    -semihosting-config enable=on,target=native -kernel $(BUILD)/$(t)/io_selftest.elf && ) true

FIRMWARE_TARGETS += $(IO_SO) $(IO_TEST_BINS) $(IO_MCU_JSON)

# the same self-test on the host: the expected hash of the MCU runs
IO_SELFTEST_HOST := $(BUILD)/host/io_selftest
$(IO_SELFTEST_HOST): firmware/mcu/io_selftest.c $(IO_SRC) $(IO_CORE) $(IO_CTRL) $(IO_HDR) $(FW_CORE_HDR) firmware/io.mk
	@mkdir -p $(@D)
	$(CC) -std=c99 $(IO_WARN) -O2 -g -DIO_SELFTEST_HOST $(IO_INC) -o $@ $< $(IO_SRC) $(IO_CORE) $(IO_CTRL)
FIRMWARE_TARGETS += $(IO_SELFTEST_HOST)

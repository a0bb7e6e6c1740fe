# core.mk - the AFSMC firmware core on the host: static and shared library, C unit tests
# (normal and -fsanitize=undefined,address builds). Included by the top Makefile.

# afsmc_batch.c (afsmc_step_n) is host-only: the MCU images and the board link the others
# (FW_CORE_SRC, firmware/sources.mk).
CORE_SRC      := $(FW_CORE_SRC) firmware/core/afsmc_batch.c
CORE_HDR      := $(wildcard firmware/include/afsmc/*.h) $(FW_CORE_HDR)
CORE_TEST_SRC := $(wildcard firmware/tests/test_*.c)
# test_lockstep_spin.c tests the Linux HAL's header-only busy-poll (firmware/hal/linux)
CORE_TEST_HDR := firmware/tests/ctest.h firmware/hal/linux/lockstep_spin.h
CORE_HOST     := $(BUILD)/host
CC_HOST       ?= gcc

CORE_WARN := -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wundef -Werror
# The library is freestanding C99 (no libc); the test programs are hosted C99 with the same warnings.
CORE_CFLAGS := -std=c99 -ffreestanding $(CORE_WARN) -O2 -g -Ifirmware/include
CORE_TEST_CFLAGS := -std=c99 $(CORE_WARN) -O1 -g -Ifirmware/include
CORE_SAN := -fsanitize=undefined,address -fno-sanitize-recover=all -fno-omit-frame-pointer

CORE_OBJ     := $(patsubst firmware/core/%.c,$(CORE_HOST)/core/%.o,$(CORE_SRC))
CORE_PIC_OBJ := $(patsubst firmware/core/%.c,$(CORE_HOST)/core/%.pic.o,$(CORE_SRC))
CORE_TESTS   := $(patsubst firmware/tests/%.c,$(CORE_HOST)/tests/%,$(CORE_TEST_SRC))
CORE_TESTS_SAN := $(addsuffix -san,$(CORE_TESTS))

CORE_LIB_A  := $(CORE_HOST)/libafsmc.a
CORE_LIB_SO := $(CORE_HOST)/libafsmc.so

FIRMWARE_TARGETS += $(CORE_LIB_A) $(CORE_LIB_SO) $(CORE_TESTS) $(CORE_TESTS_SAN)

.PHONY: core core-tests
core: $(CORE_LIB_A) $(CORE_LIB_SO)
core-tests: $(CORE_TESTS) $(CORE_TESTS_SAN)

$(CORE_HOST)/core/%.o: firmware/core/%.c $(CORE_HDR)
	@mkdir -p $(@D)
	$(CC_HOST) $(CORE_CFLAGS) -c $< -o $@

$(CORE_HOST)/core/%.pic.o: firmware/core/%.c $(CORE_HDR)
	@mkdir -p $(@D)
	$(CC_HOST) $(CORE_CFLAGS) -fPIC -c $< -o $@

$(CORE_LIB_A): $(CORE_OBJ)
	@mkdir -p $(@D)
	rm -f $@ && ar rcs $@ $^

$(CORE_LIB_SO): $(CORE_PIC_OBJ)
	@mkdir -p $(@D)
	$(CC_HOST) -shared -o $@ $^

$(CORE_HOST)/tests/%: firmware/tests/%.c $(CORE_SRC) $(CORE_HDR) $(CORE_TEST_HDR)
	@mkdir -p $(@D)
	$(CC_HOST) $(CORE_TEST_CFLAGS) $< $(CORE_SRC) -o $@

$(CORE_HOST)/tests/%-san: firmware/tests/%.c $(CORE_SRC) $(CORE_HDR) $(CORE_TEST_HDR)
	@mkdir -p $(@D)
	$(CC_HOST) $(CORE_TEST_CFLAGS) $(CORE_SAN) $< $(CORE_SRC) -o $@

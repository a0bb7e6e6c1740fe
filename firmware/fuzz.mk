# libFuzzer targets (issue 12). Included by the top Makefile.
#
# clang from Debian's packages (scripts/install-system-deps.sh: clang, libclang-rt-14-dev)
# with -fsanitize=fuzzer,address,undefined; the firmware's strict warnings as errors. The
# harnesses are tests/fuzz/fuzz_*.c; their seed corpora tests/fuzz/corpus/<target>/ (made by
# tools/fuzz_seeds.py from the tests' valid frames); inputs that once broke an invariant
# tests/fuzz/regressions/<target>/ (tests/test_fuzz.py runs them and a short fuzz of each).
#
#   make fuzz [FUZZ_S=60]   each target for FUZZ_S seconds, one JSON line per target

FUZZ_CC     ?= clang
FUZZ_DIR    := $(BUILD)/fuzz
FUZZ_S      ?= 60
FUZZ_SAN    := -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
FUZZ_WARN   := -Wall -Wextra -Wconversion -Wsign-conversion -Wshadow -Wundef -Werror
# the board's sensor-mode modules (firmware/sources.mk)
FUZZ_IO_SRC := $(FW_IO_SRC)
FUZZ_IO_INC := $(FW_IO_INC)
FUZZ_BASE   := $(FUZZ_SAN) -g -O1 $(FUZZ_WARN) -Ifirmware/include -Ifirmware/board $(FUZZ_IO_INC) $(GEN_INC) -Itests/fuzz
FUZZ_C99    := -std=c99 -Wpedantic $(FUZZ_BASE)
# (firmware/mavlink.mk is read after this file: its paths are spelled here)
FUZZ_MAV_INC := $(BUILD)/mavlink/include
FUZZ_MAV_HDR := $(FUZZ_MAV_INC)/afsmc_board/mavlink.h
FUZZ_MAV_SRC := firmware/mavlink/mav_link.c firmware/mavlink/mav_board.c firmware/mavlink/f32_fixed.c
FUZZ_MAV    := -std=gnu99 $(FUZZ_BASE) -Ifirmware/mavlink -isystem $(FUZZ_MAV_INC)/afsmc_board -isystem $(FUZZ_MAV_INC)
FUZZ_CORE   := $(FW_CORE_SRC)
FUZZ_BOARD  := firmware/board/tb_proto.c firmware/board/board.c firmware/board/board_can.c $(FUZZ_IO_SRC)
FUZZ_HDRS   := $(wildcard firmware/board/*.h firmware/include/afsmc/*.h firmware/mavlink/*.h tests/fuzz/*.h \
                          firmware/sensor/*.h firmware/estimator/*.h firmware/thrust/*.h) $(GEN_C_HDR) \
               $(FW_CORE_HDR)
FUZZ_TARGETS := can mavlink core params sensor
FUZZ_BINS   := $(addprefix $(FUZZ_DIR)/fuzz_,$(FUZZ_TARGETS))

HAVE_CLANG := $(shell command -v $(FUZZ_CC) >/dev/null 2>&1 && echo yes)
ifeq ($(HAVE_CLANG),yes)
FIRMWARE_TARGETS += $(FUZZ_BINS)
endif

$(FUZZ_DIR)/fuzz_can: tests/fuzz/fuzz_can.c $(FUZZ_BOARD) $(FUZZ_CORE) $(FUZZ_HDRS) firmware/fuzz.mk
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_C99) -o $@ tests/fuzz/fuzz_can.c $(FUZZ_BOARD) $(FUZZ_CORE)

$(FUZZ_DIR)/fuzz_core: tests/fuzz/fuzz_core.c $(FUZZ_CORE) $(FUZZ_HDRS) firmware/fuzz.mk
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_C99) -o $@ tests/fuzz/fuzz_core.c $(FUZZ_CORE)

$(FUZZ_DIR)/fuzz_params: tests/fuzz/fuzz_params.c firmware/board/board.c firmware/mavlink/f32_fixed.c $(FUZZ_IO_SRC) $(FUZZ_CORE) $(FUZZ_HDRS) firmware/fuzz.mk
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_C99) -Ifirmware/mavlink -o $@ tests/fuzz/fuzz_params.c firmware/board/board.c \
	  firmware/mavlink/f32_fixed.c $(FUZZ_IO_SRC) $(FUZZ_CORE)

$(FUZZ_DIR)/fuzz_mavlink: tests/fuzz/fuzz_mavlink.c $(FUZZ_MAV_SRC) firmware/board/board.c $(FUZZ_IO_SRC) $(FUZZ_CORE) $(FUZZ_HDRS) $(FUZZ_MAV_HDR) firmware/fuzz.mk
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_MAV) -o $@ tests/fuzz/fuzz_mavlink.c $(FUZZ_MAV_SRC) firmware/board/board.c $(FUZZ_IO_SRC) $(FUZZ_CORE)

$(FUZZ_DIR)/fuzz_sensor: tests/fuzz/fuzz_sensor.c $(FUZZ_IO_SRC) firmware/core/fixed.c $(FUZZ_HDRS) firmware/fuzz.mk
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_C99) -o $@ tests/fuzz/fuzz_sensor.c firmware/sensor/ms5837.c firmware/sensor/sensor_health.c \
	  firmware/estimator/depth_est.c firmware/core/fixed.c

.PHONY: fuzz fuzz-build
fuzz-build: $(FUZZ_BINS)

fuzz: venv fuzz-build
	@$(PY) tools/fuzz_run.py --seconds $(FUZZ_S) $(FUZZ_TARGETS)

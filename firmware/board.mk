# board.mk - the thruster board layer (firmware/board/), its Linux target build/host/thruster-board
# (firmware/hal/linux/), a shared library of the board layer for the host tests, and the
# Cortex-M4 size of the board layer. Included by the top Makefile.
#
# Another link joins the Linux target by adding its objects as extra prerequisites of the
# binary (the link rule uses $^), e.g. in mavlink.mk:
#     $(BOARD_BIN): $(BUILD)/host/mavlink/hal_mavlink_udp.o
# and defining hal_mavlink_open() (firmware/hal/linux/link.h).

BOARD_HOST_DIR := $(BUILD)/host/board
BOARD_BIN      := $(BUILD)/host/thruster-board
BOARD_SO       := $(BUILD)/host/libthruster_board.so
BOARD_CC       ?= gcc

BOARD_FW_SRC   := firmware/board/tb_proto.c firmware/board/board.c firmware/board/board_can.c
BOARD_CORE_SRC := $(FW_CORE_SRC)
# the sensor mode's modules (firmware/io.mk builds them alone; here they join the board)
BOARD_IO_SRC   := $(FW_IO_SRC)
BOARD_IO_INC   := $(FW_IO_INC)
BOARD_HAL_SRC  := firmware/hal/linux/main.c firmware/hal/linux/clock.c firmware/hal/linux/socketcan.c
BOARD_HDR      := $(wildcard firmware/board/*.h firmware/include/afsmc/*.h firmware/hal/linux/*.h) \
                  $(FW_IO_HDR) $(FW_CORE_HDR) \
                  $(GEN_C_HDR)

BOARD_WARN   := -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wundef -Werror
# Board layer and core: freestanding C99, as on the MCU.
BOARD_CFLAGS := -std=c99 -ffreestanding $(BOARD_WARN) -O2 -g -Ifirmware/include -Ifirmware/board $(BOARD_IO_INC) $(GEN_INC)
# Linux HAL: hosted C99 with the POSIX/Linux interfaces (timerfd, SocketCAN).
BOARD_HAL_CFLAGS := -std=c99 -D_GNU_SOURCE $(BOARD_WARN) -O2 -g -Ifirmware/include -Ifirmware/board $(BOARD_IO_INC) $(GEN_INC) \
                    -Ifirmware/hal/linux

BOARD_FW_OBJ   := $(patsubst firmware/board/%.c,$(BOARD_HOST_DIR)/%.o,$(BOARD_FW_SRC))
BOARD_CORE_OBJ := $(patsubst firmware/core/%.c,$(BOARD_HOST_DIR)/core_%.o,$(BOARD_CORE_SRC))
BOARD_HAL_OBJ  := $(patsubst firmware/hal/linux/%.c,$(BOARD_HOST_DIR)/hal_%.o,$(BOARD_HAL_SRC))
BOARD_IO_OBJ   := $(foreach s,$(BOARD_IO_SRC),$(BOARD_HOST_DIR)/io_$(notdir $(s:.c=.o)))
BOARD_PIC_OBJ  := $(patsubst %.o,%.pic.o,$(BOARD_FW_OBJ) $(BOARD_CORE_OBJ) $(BOARD_IO_OBJ))

FIRMWARE_TARGETS += $(BOARD_BIN) $(BOARD_SO)
BENCH_TARGETS += board-size

.PHONY: board board-size
board: $(BOARD_BIN) $(BOARD_SO) $(BUILD)/host/libthruster_board-ubsan.so

$(BOARD_HOST_DIR)/%.o: firmware/board/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_CFLAGS) -c $< -o $@

$(BOARD_HOST_DIR)/core_%.o: firmware/core/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_CFLAGS) -c $< -o $@

define BOARD_IO_RULES
$(BOARD_HOST_DIR)/io_$(notdir $(1:.c=.o)): $(1) $(BOARD_HDR) firmware/board.mk
	@mkdir -p $$(@D)
	$$(BOARD_CC) $$(BOARD_CFLAGS) -c $$< -o $$@
$(BOARD_HOST_DIR)/io_$(notdir $(1:.c=.pic.o)): $(1) $(BOARD_HDR) firmware/board.mk
	@mkdir -p $$(@D)
	$$(BOARD_CC) $$(BOARD_CFLAGS) -fPIC -c $$< -o $$@
$(BUILD)/cortex-m4/board/io_$(notdir $(1:.c=.o)): $(1) $(BOARD_HDR) firmware/board.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $$(BOARD_M4_FLAGS) -c $$< -o $$@
endef
$(foreach s,$(BOARD_IO_SRC),$(eval $(call BOARD_IO_RULES,$(s))))

$(BOARD_HOST_DIR)/hal_%.o: firmware/hal/linux/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_HAL_CFLAGS) -c $< -o $@

$(BOARD_HOST_DIR)/%.pic.o: firmware/board/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_CFLAGS) -fPIC -c $< -o $@

$(BOARD_HOST_DIR)/core_%.pic.o: firmware/core/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_CFLAGS) -fPIC -c $< -o $@

$(BOARD_BIN): $(BOARD_HAL_OBJ) $(BOARD_FW_OBJ) $(BOARD_CORE_OBJ) $(BOARD_IO_OBJ)
	@mkdir -p $(@D)
	$(BOARD_CC) -o $@ $^

$(BOARD_SO): $(BOARD_PIC_OBJ)
	@mkdir -p $(@D)
	$(BOARD_CC) -shared -o $@ $^

# Cortex-M4 (thumb, -Os): size of the board layer alone and with the core.
BOARD_M4_DIR   := $(BUILD)/cortex-m4/board
BOARD_M4_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft -Os -ffunction-sections -fdata-sections \
                  -std=c99 -ffreestanding $(BOARD_WARN) -Ifirmware/include -Ifirmware/board $(BOARD_IO_INC) $(GEN_INC)
BOARD_M4_OBJ   := $(patsubst firmware/board/%.c,$(BOARD_M4_DIR)/%.o,$(BOARD_FW_SRC))
BOARD_M4_CORE  := $(patsubst firmware/core/%.c,$(BOARD_M4_DIR)/core_%.o,$(BOARD_CORE_SRC)) \
                  $(foreach s,$(BOARD_IO_SRC),$(BOARD_M4_DIR)/io_$(notdir $(s:.c=.o)))

$(BOARD_M4_DIR)/%.o: firmware/board/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	arm-none-eabi-gcc $(BOARD_M4_FLAGS) -c $< -o $@

$(BOARD_M4_DIR)/core_%.o: firmware/core/%.c $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	arm-none-eabi-gcc $(BOARD_M4_FLAGS) -c $< -o $@

board-size: $(BOARD_M4_OBJ) $(BOARD_M4_CORE)
	@echo "board layer on Cortex-M4 (arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -Os):"
	@arm-none-eabi-size -t $(BOARD_M4_OBJ)
	@echo "with the AFSMC core:"
	@arm-none-eabi-size -t $(BOARD_M4_OBJ) $(BOARD_M4_CORE) | tail -1
	@printf 'sizeof(board_t) = '; echo '#include "board.h"' > $(BOARD_M4_DIR)/sz.c; \
	  echo 'char sz[sizeof(board_t)];' >> $(BOARD_M4_DIR)/sz.c; \
	  arm-none-eabi-gcc $(BOARD_M4_FLAGS) -c $(BOARD_M4_DIR)/sz.c -o $(BOARD_M4_DIR)/sz.o && \
	  h=$$(arm-none-eabi-nm -S $(BOARD_M4_DIR)/sz.o | awk '{ print $$2 }') && echo "$$((16#$$h)) bytes (RAM, one board incl. core config and state)"

# `make sil` (TRANSPORT=vcan, the default): both paper cases, lockstep, over SocketCAN vcan0,
# in ONE VM boot where the kernel has no SocketCAN (results/sil-vcan/<case>/, with bus.log).
# One command: progress lines, both cases even if one fails, a closing table, exit 1 on failure.
.PHONY: sil-vcan
sil-vcan: $(VENV)/.installed firmware
	@$(AFSMC) sil paper-known paper-uncertain --transport vcan --lockstep --out $(OUT)/sil-vcan

# The board layer and core under -fsanitize=undefined (no recovery: any UB aborts), for the
# host tests (tests/test_board_ubsan.py runs the board-layer tests against it).
BOARD_UBSAN_SO := $(BUILD)/host/libthruster_board-ubsan.so
FIRMWARE_TARGETS += $(BOARD_UBSAN_SO)
$(BOARD_UBSAN_SO): $(BOARD_FW_SRC) $(BOARD_CORE_SRC) $(BOARD_IO_SRC) $(BOARD_HDR) firmware/board.mk
	@mkdir -p $(@D)
	$(BOARD_CC) $(BOARD_CFLAGS) -fPIC -shared -fsanitize=undefined -fno-sanitize-recover=all \
	  -o $@ $(BOARD_FW_SRC) $(BOARD_CORE_SRC) $(BOARD_IO_SRC)

# `make bench-vcan`: SIL real-time factor over vcan0 (lockstep) with the per-step breakdown,
# and the realtime mode's timer jitter; in the VM where the kernel has no SocketCAN.
.PHONY: bench-vcan
bench-vcan: $(VENV)/.installed $(BOARD_BIN)
	@mkdir -p $(BUILD)/bench-vcan
	@$(PY) -m afsmc.vm --rwdir $(BUILD)/bench-vcan -- $(abspath $(PY)) -m afsmc.bench.vcan_bench \
	  --out $(abspath $(BUILD))/bench-vcan
BENCH_TARGETS += bench-vcan

# Processor in the loop (issue 13): the thruster board as a Cortex-M image that QEMU runs and
# the host drives over the image's UART (`afsmc pil`). Included by the top Makefile.
#
#   build/<target>/pil_board.elf    board layer + MAVLink adapter and link + core, with
#                                   firmware/hal/cortexm (main loop, startup, SysTick, stack
#                                   paint, step timing, the stream framer's user) and the
#                                   target's UART driver: firmware/hal/mps2 (CMSDK APB UART,
#                                   mps2-an385 / an386) or firmware/hal/microbit (nRF51 UART)
#   build/<target>/pil_board.json   check_image.py: no float helper, no heap, no printf, no FPU
#                                   instruction, no 64-bit division reachable from afsmc_step;
#                                   flash and RAM (also in build/mcu-size.txt)
#
# The same sources as the Linux board (firmware/board, firmware/mavlink); only the hal
# differs. afsmc_step is linked with --wrap so that the hal times the core alone without a
# change to the board's sources (firmware/hal/cortexm/step_time.h).

PIL_TARGETS := cortex-m4 cortex-m3 cortex-m0plus
PIL_HAL_cortex-m4 := mps2
PIL_HAL_cortex-m3 := mps2
PIL_HAL_cortex-m0plus := microbit
PIL_QEMU_cortex-m4 := mps2-an386
PIL_QEMU_cortex-m3 := mps2-an385
PIL_QEMU_cortex-m0plus := microbit
PIL_ARCH_cortex-m4 := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
PIL_ARCH_cortex-m3 := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
PIL_ARCH_cortex-m0plus := -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft
PIL_LDS_cortex-m4 := mem_mps2.ld
PIL_LDS_cortex-m3 := mem_mps2.ld
PIL_LDS_cortex-m0plus := mem_microbit.ld

# The core at the optimisation `make bench-mcu` measures (mcu.mk's MCU_OPT and, for its
# configure-time half afsmc_config.c, MCU_CONFIG_OPT), the rest for size (-Os).
PIL_CORE_OPT ?= -O2 -fno-schedule-insns
PIL_CONFIG_OPT ?= -Os
# and mcu.mk's per-target additions for the core (MCU_CORE_OPT_<target>: Cortex-M0+)
PIL_CORE_OPT_cortex-m0plus ?= $(MCU_CORE_OPT_cortex-m0plus)
PIL_OPT ?= -Os
PIL_COMMON := -ffreestanding -fno-builtin -fno-tree-loop-distribute-patterns -g \
              -ffunction-sections -fdata-sections -fstack-usage \
              -Wall -Wextra -Wconversion -Wsign-conversion -Wshadow -Wundef -Wdouble-promotion \
              -Wcast-align -Werror
PIL_INCS := -Ifirmware/include -Ifirmware/board $(GEN_INC) -Ifirmware/mcu -Ifirmware/mavlink \
            -Ifirmware/hal/cortexm $(FW_IO_INC)
PIL_C99 := -std=c99 -Wpedantic $(PIL_COMMON) $(PIL_INCS)
# sources that include the generated MAVLink headers (anonymous unions): gnu99, the headers
# as system headers (firmware/mavlink.mk)
PIL_GNU99 := -std=gnu99 $(PIL_COMMON) $(PIL_INCS) -isystem $(MAV_INC)/afsmc_board -isystem $(MAV_INC)

# the board with its sensor-mode modules (firmware/sources.mk)
PIL_BOARD_SRC := firmware/board/board.c firmware/board/tb_proto.c $(FW_IO_SRC)
PIL_CORE_SRC := $(FW_CORE_SRC)
PIL_MAV_SRC := firmware/mavlink/mav_link.c firmware/mavlink/mav_board.c firmware/mavlink/mav_stream.c
PIL_F32_SRC := firmware/mavlink/f32_fixed.c
PIL_CM_C99_SRC := $(addprefix firmware/hal/cortexm/,startup.c systick.c stack.c rx_ring.c \
                  step_time.c pil_main.c)
PIL_CM_GNU99_SRC := firmware/hal/cortexm/pil_report.c
PIL_CAN_CM_SRC := $(addprefix firmware/hal/cortexm/,startup.c systick.c stack.c rx_ring.c \
                  slcan.c pil_can.c)
PIL_HDR := $(wildcard firmware/hal/cortexm/*.h firmware/mavlink/*.h firmware/board/*.h \
             firmware/include/afsmc/*.h firmware/mcu/*.h firmware/sensor/*.h \
             firmware/estimator/*.h firmware/thrust/*.h) $(FW_CORE_HDR) $(GEN_C_HDR)

define PIL_RULES
PIL_DIR_$(1) := $(BUILD)/$(1)/pil
PIL_OBJ_$(1) := $$(patsubst firmware/%.c,$(BUILD)/$(1)/pil/%.o,$(PIL_BOARD_SRC) $(PIL_CORE_SRC) \
    $(PIL_MAV_SRC) $(PIL_F32_SRC) $(PIL_CM_C99_SRC) $(PIL_CM_GNU99_SRC) firmware/mcu/semihost.c \
    $(wildcard firmware/hal/$(PIL_HAL_$(1))/*.c))
PIL_DEFS_$(1) := -DPIL_TARGET_NAME='"$(1)"'

$(BUILD)/$(1)/pil/core/%.o: firmware/core/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_CORE_OPT) $(PIL_CORE_OPT_$(1)) -c $$< -o $$@
$(BUILD)/$(1)/pil/core/afsmc_config.o: firmware/core/afsmc_config.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_CONFIG_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/board/%.o: firmware/board/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/sensor/%.o: firmware/sensor/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/estimator/%.o: firmware/estimator/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/thrust/%.o: firmware/thrust/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/mavlink/f32_fixed.o: firmware/mavlink/f32_fixed.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/mavlink/mav_stream.o: firmware/mavlink/mav_stream.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/mavlink/%.o: firmware/mavlink/%.c $(PIL_HDR) $(MAV_HEADER) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_GNU99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/hal/cortexm/pil_report.o: firmware/hal/cortexm/pil_report.c $(PIL_HDR) $(MAV_HEADER) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_GNU99) $(PIL_OPT) -c $$< -o $$@
$(BUILD)/$(1)/pil/hal/%.o: firmware/hal/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) $$(PIL_DEFS_$(1)) -c $$< -o $$@
$(BUILD)/$(1)/pil/mcu/%.o: firmware/mcu/%.c $(PIL_HDR) firmware/pil.mk
	@mkdir -p $$(@D)
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) $(PIL_C99) $(PIL_OPT) -c $$< -o $$@

$(BUILD)/$(1)/pil_board.elf: $$(PIL_OBJ_$(1)) firmware/mcu/sections.ld firmware/mcu/$(PIL_LDS_$(1))
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) -nostdlib -nostartfiles -Wl,--gc-sections -Lfirmware/mcu \
	  -Wl,--wrap=afsmc_step -T $(PIL_LDS_$(1)) -Wl,-Map=$$(@:.elf=.map) $$(filter %.o,$$^) -lgcc -o $$@

# the CAN protocol over the same UART as SLCAN lines (afsmc pil --link slcan)
PIL_CAN_OBJ_$(1) := $$(patsubst firmware/%.c,$(BUILD)/$(1)/pil/%.o,$(PIL_BOARD_SRC) \
    firmware/board/board_can.c $(PIL_CORE_SRC) $(PIL_CAN_CM_SRC) firmware/mcu/semihost.c \
    $(wildcard firmware/hal/$(PIL_HAL_$(1))/*.c))
$(BUILD)/$(1)/pil_board_slcan.elf: $$(PIL_CAN_OBJ_$(1)) firmware/mcu/sections.ld firmware/mcu/$(PIL_LDS_$(1))
	arm-none-eabi-gcc $(PIL_ARCH_$(1)) -nostdlib -nostartfiles -Wl,--gc-sections -Lfirmware/mcu \
	  -T $(PIL_LDS_$(1)) -Wl,-Map=$$(@:.elf=.map) $$(filter %.o,$$^) -lgcc -o $$@
$(BUILD)/$(1)/pil_board_slcan.json: $(BUILD)/$(1)/pil_board_slcan.elf firmware/mcu/check_image.py
	@python3 firmware/mcu/check_image.py $$< --target $(1) --step afsmc_step \
	  --api afsmc_configure,afsmc_reset --state-symbol afsmc_pil_can_board \
	  --su $$(patsubst %.o,%.su,$$(filter %/core/fixed.o %/core/afsmc.o %/core/afsmc_config.o,$$(PIL_CAN_OBJ_$(1)))) \
	  --json $$@.tmp >/dev/null
	@mv $$@.tmp $$@

$(BUILD)/$(1)/pil_board.json: $(BUILD)/$(1)/pil_board.elf firmware/mcu/check_image.py
	@python3 firmware/mcu/check_image.py $$< --target $(1) --step afsmc_step \
	  --api afsmc_configure,afsmc_reset --state-symbol afsmc_pil_board \
	  --su $$(patsubst %.o,%.su,$$(filter %/core/fixed.o %/core/afsmc.o %/core/afsmc_config.o,$$(PIL_OBJ_$(1)))) \
	  --json $$@.tmp >/dev/null
	@mv $$@.tmp $$@
endef
$(foreach t,$(PIL_TARGETS),$(eval $(call PIL_RULES,$(t))))

PIL_ELVES := $(foreach t,$(PIL_TARGETS),$(BUILD)/$(t)/pil_board.elf $(BUILD)/$(t)/pil_board_slcan.elf)
PIL_SIZES := $(foreach t,$(PIL_TARGETS),$(BUILD)/$(t)/pil_board.json)
PIL_SLCAN_SIZES := $(foreach t,$(PIL_TARGETS),$(BUILD)/$(t)/pil_board_slcan.json)
FIRMWARE_TARGETS += $(PIL_ELVES) $(PIL_SIZES) $(PIL_SLCAN_SIZES)

# build/mcu-size.txt (firmware/mcu.mk) gets a second table: the PIL board images
$(BUILD)/mcu-size.txt: $(PIL_SIZES) $(PIL_SLCAN_SIZES) firmware/hal/cortexm/pil_size.py
PIL_SIZE_CMD = python3 firmware/hal/cortexm/pil_size.py $(PIL_SIZES) $(PIL_SLCAN_SIZES) >> $@

.PHONY: pil
pil: $(PIL_ELVES) $(PIL_SIZES) $(PIL_SLCAN_SIZES) $(MAV_PY_STAMP)

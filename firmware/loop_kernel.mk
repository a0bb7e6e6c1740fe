# loop_kernel.mk - the closed loop's C kernel for lockstep SIL (issue 15).
#
# build/host/libafsmc_loop.so is afsmc.sim's state-mode loop (host/afsmc/loop_kernel.c: the
# plant's RK4, d(t), the reference, the trace rows) and the MAVLink/UDP link's lockstep
# exchange as its stepper (host/afsmc/transport/mavlink_kernel.c). Not firmware. Like the
# campaign kernel it must round every double exactly as Python does: -ffp-contract=off (no
# FMA contraction), no -ffast-math, no -march (SSE2 doubles).
LOOP_KERNEL_SO := $(BUILD)/host/libafsmc_loop.so
LOOP_KERNEL_SRC := host/afsmc/loop_kernel.c host/afsmc/transport/mavlink_kernel.c
LOOP_KERNEL_CFLAGS := -std=c99 -O2 -g -fPIC -ffp-contract=off -fno-fast-math \
	-fno-unsafe-math-optimizations -frounding-math -Wall -Wextra -Wpedantic -Wconversion \
	-Wshadow -Wdouble-promotion -Werror -isystem $(BUILD)/mavlink/include \
	-Ifirmware/hal/linux
# (firmware/hal/linux: the lockstep busy-poll shared with the board, lockstep_spin.h)
# (mavgen's checksum.h: firmware/mavlink.mk is read after this file, so its path is spelled here)
LOOP_KERNEL_MAV := $(BUILD)/mavlink/include/afsmc_board/mavlink.h

$(LOOP_KERNEL_SO): $(LOOP_KERNEL_SRC) host/afsmc/loop_kernel.h firmware/hal/linux/lockstep_spin.h $(LOOP_KERNEL_MAV) firmware/loop_kernel.mk
	@mkdir -p $(@D)
	$(CC_HOST) $(LOOP_KERNEL_CFLAGS) -shared $(LOOP_KERNEL_SRC) -o $@ -lm
FIRMWARE_TARGETS += $(LOOP_KERNEL_SO)

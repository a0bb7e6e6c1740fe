# inproc.mk - the MAVLink adapter and the board layer in one host shared library with no
# socket (firmware/hal/inproc/mav_inproc.c), for tests/test_mavlink_inproc.py: signing,
# replay and the 32-bit sequence window without a board process. Included by the top Makefile
# (in any order: the prerequisites below name their files, the recipe's flags are mavlink.mk's
# and are expanded only when it runs).

MAV_INPROC_SO  := $(BUILD)/host/libafsmc_mav_inproc.so
MAV_INPROC_SRC := firmware/hal/inproc/mav_inproc.c firmware/mavlink/mav_link.c \
                  firmware/mavlink/mav_board.c firmware/mavlink/f32_fixed.c \
                  firmware/board/board.c firmware/board/tb_proto.c \
                  firmware/core/afsmc.c firmware/core/fixed.c

MAV_INPROC_HDR := $(wildcard firmware/mavlink/*.h firmware/board/*.h firmware/include/afsmc/*.h)

$(MAV_INPROC_SO): $(MAV_INPROC_SRC) $(MAV_INPROC_HDR) $(BUILD)/mavlink/include/afsmc_board/mavlink.h \
                  firmware/inproc.mk
	@mkdir -p $(@D)
	$(CC) -std=gnu99 $(MAV_WARN) -O1 -g -fPIC -shared $(MAV_INCS) \
	  -isystem $(MAV_INC)/afsmc_board -isystem $(MAV_INC) -o $@ $(MAV_INPROC_SRC)

.PHONY: mav-inproc
mav-inproc: $(MAV_INPROC_SO)
FIRMWARE_TARGETS += $(MAV_INPROC_SO)

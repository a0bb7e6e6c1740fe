# inproc.mk - the MAVLink adapter and the board layer in one host shared library with no
# socket (firmware/hal/inproc/mav_inproc.c), for tests/test_mavlink_inproc*.py: signing,
# replay, the 32-bit sequence window and every message the board sends, without a board
# process. Included by the top Makefile (in any order: the prerequisites below name their
# files; the flags are mavlink.mk's and are expanded only when a recipe runs). One object per
# source, so that a change to one file (or one mutant of it, `make mutate`) rebuilds only it.

MAV_INPROC_SO  := $(BUILD)/host/libafsmc_mav_inproc.so
MAV_INPROC_DIR := $(BUILD)/host/inproc
MAV_INPROC_SRC := firmware/hal/inproc/mav_inproc.c firmware/mavlink/mav_link.c \
                  firmware/mavlink/mav_board.c firmware/mavlink/f32_fixed.c \
                  firmware/board/board.c firmware/board/tb_proto.c \
                  $(FW_CORE_SRC) \
                  $(FW_IO_SRC)
MAV_INPROC_OBJ := $(addprefix $(MAV_INPROC_DIR)/,$(notdir $(MAV_INPROC_SRC:.c=.o)))
MAV_INPROC_HDR := $(wildcard firmware/mavlink/*.h firmware/board/*.h firmware/include/afsmc/*.h) $(GEN_C_HDR) \
                  $(FW_IO_HDR) $(FW_CORE_HDR) \
                  $(BUILD)/mavlink/include/afsmc_board/mavlink.h firmware/inproc.mk

define MAV_INPROC_RULE
$(MAV_INPROC_DIR)/$(notdir $(1:.c=.o)): $(1) $(MAV_INPROC_HDR)
	@mkdir -p $$(@D)
	$$(CC) -std=gnu99 $$(MAV_WARN) -O1 -g -fPIC $$(MAV_INCS) \
	  -isystem $$(MAV_INC)/afsmc_board -isystem $$(MAV_INC) -c $$< -o $$@
endef
$(foreach s,$(MAV_INPROC_SRC),$(eval $(call MAV_INPROC_RULE,$(s))))

$(MAV_INPROC_SO): $(MAV_INPROC_OBJ)
	@mkdir -p $(@D)
	$(CC) -shared -o $@ $^

.PHONY: mav-inproc
mav-inproc: $(MAV_INPROC_SO)
FIRMWARE_TARGETS += $(MAV_INPROC_SO)

# The same sources under -fsanitize=address,undefined (no recovery: the first finding aborts),
# for tests/test_mavlink_asan.py, which reruns the in-process tests against it with libasan
# preloaded into Python: a read or write past a message's payload is caught there even where
# the bytes on the wire come out the same.
MAV_INPROC_ASAN_SO := $(BUILD)/host/libafsmc_mav_inproc-asan.so
$(MAV_INPROC_ASAN_SO): $(MAV_INPROC_SRC) $(MAV_INPROC_HDR)
	@mkdir -p $(@D)
	$(CC) -std=gnu99 $(MAV_WARN) -O1 -g -fPIC -shared -fno-omit-frame-pointer \
	  -fsanitize=address,undefined -fno-sanitize-recover=all $(MAV_INCS) \
	  -isystem $(MAV_INC)/afsmc_board -isystem $(MAV_INC) -o $@ $(MAV_INPROC_SRC)
FIRMWARE_TARGETS += $(MAV_INPROC_ASAN_SO)

# protocol.mk - what the build generates from protocol/ before any firmware is compiled.
# Included by the top Makefile BEFORE firmware/*.mk (their rules name these files).
#
# protocol/parameters.toml is the one source of the board's parameters; tools/gen_params.py
# (system python3, standard library only) writes into $(GEN_DIR):
#   board_params.h, board_params_table.h  C enum and table (firmware/board, every target)
#   thruster_board.dbc                     protocol/thruster_board.dbc.in + the parameter VAL_s
#   parameters.json                        the host's table (afsmc.params)
#   PARAMETERS.md                          the table for people
# Nothing generated is committed (tests/test_generated.py checks it).

GEN_DIR      := $(BUILD)/generated
GEN_SRC      := protocol/parameters.toml protocol/thruster_board.dbc.in tools/gen_params.py
GEN_STAMP    := $(GEN_DIR)/.stamp
GEN_C_HDR    := $(GEN_DIR)/board_params.h $(GEN_DIR)/board_params_table.h
GEN_DBC      := $(GEN_DIR)/thruster_board.dbc
GEN_FILES    := $(GEN_C_HDR) $(GEN_DBC) $(GEN_DIR)/parameters.json $(GEN_DIR)/PARAMETERS.md
GEN_INC      := -I$(GEN_DIR)

$(GEN_STAMP): $(GEN_SRC) protocol/protocol.mk
	@python3 tools/gen_params.py --toml protocol/parameters.toml \
	  --dbc-template protocol/thruster_board.dbc.in --out $(GEN_DIR)
	@touch $@
$(GEN_FILES): $(GEN_STAMP) ;

.PHONY: generated
generated: $(GEN_FILES)
FIRMWARE_TARGETS += $(GEN_FILES)

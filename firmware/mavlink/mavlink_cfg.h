/* Configuration of the generated MAVLink C library for the board; include this instead of
 * <mavlink.h> directly. No convenience send path (the board packs into a buffer and sends
 * one datagram), no float conversion helpers (math.h), helpers static inline. Not
 * MAVLINK_CHECK_MESSAGE_LENGTH: it refuses MAVLink 2 payloads trimmed of trailing zeros. */
#ifndef AFSMC_MAVLINK_CFG_H
#define AFSMC_MAVLINK_CFG_H

#define MAVLINK_HELPER static inline
#define MAVLINK_NO_CONVERSION_HELPERS
#define MAVLINK_COMM_NUM_BUFFERS 1
#define MAVLINK_MAX_SIGNING_STREAMS 8
#define MAVLINK_GET_MSG_ENTRY /* the board's own table, below */
#include "mavlink_types.h"
/* declared before the library's helpers, which call it */
MAVLINK_HELPER const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid);
#include "afsmc_board/mavlink.h"

/* The messages the board receives or sends, and only those: their CRC_EXTRA and lengths
 * from the generated headers (nothing copied by hand). The generated table of the whole
 * dialect (common.xml included) is 2.6 KB of flash on an MCU; a frame of any other message
 * is counted rx_unknown_id, CRC unchecked, exactly as one of a message the dialect lacks.
 * flags and target offsets stay 0: they serve the library's routing, which the board does
 * not use (mav_board.c reads each message's target itself). */
#define AFSMC_MSG_ENTRY(name) \
    {MAVLINK_MSG_ID_##name, MAVLINK_MSG_ID_##name##_CRC, MAVLINK_MSG_ID_##name##_MIN_LEN, \
     MAVLINK_MSG_ID_##name##_LEN, 0, 0, 0}

MAVLINK_HELPER const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid)
{
    static const mavlink_msg_entry_t entries[] = {
        AFSMC_MSG_ENTRY(HEARTBEAT), AFSMC_MSG_ENTRY(SYS_STATUS),
        AFSMC_MSG_ENTRY(PARAM_REQUEST_READ), AFSMC_MSG_ENTRY(PARAM_REQUEST_LIST),
        AFSMC_MSG_ENTRY(PARAM_VALUE), AFSMC_MSG_ENTRY(PARAM_SET),
        AFSMC_MSG_ENTRY(COMMAND_LONG), AFSMC_MSG_ENTRY(COMMAND_ACK),
        AFSMC_MSG_ENTRY(FILE_TRANSFER_PROTOCOL), AFSMC_MSG_ENTRY(NAMED_VALUE_FLOAT),
        AFSMC_MSG_ENTRY(STATUSTEXT), AFSMC_MSG_ENTRY(AUTOPILOT_VERSION),
        AFSMC_MSG_ENTRY(ACTUATOR_OUTPUT_STATUS),
        AFSMC_MSG_ENTRY(AFSMC_STATE_SAMPLE), AFSMC_MSG_ENTRY(AFSMC_THRUST),
        AFSMC_MSG_ENTRY(AFSMC_LINK_STATUS), AFSMC_MSG_ENTRY(AFSMC_BOARD_STATUS),
        AFSMC_MSG_ENTRY(AFSMC_PARAM_REFUSED), AFSMC_MSG_ENTRY(AFSMC_SENSOR_SAMPLE),
        AFSMC_MSG_ENTRY(AFSMC_ESC), AFSMC_MSG_ENTRY(AFSMC_SIM_TIME),
        AFSMC_MSG_ENTRY(AFSMC_TARGET_STATUS),
    };
    uint32_t i;
    for (i = 0u; i < (uint32_t)(sizeof entries / sizeof entries[0]); i++) {
        if (entries[i].msgid == msgid) {
            return &entries[i];
        }
    }
    return NULL;
}

#endif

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
#include "afsmc_board/mavlink.h"

#endif

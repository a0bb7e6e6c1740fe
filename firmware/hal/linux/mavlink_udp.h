/* Linux HAL of the MAVLink link: UDP socket, clocks, the lockstep and realtime loops. */
#ifndef TB_HAL_LINUX_MAVLINK_UDP_H
#define TB_HAL_LINUX_MAVLINK_UDP_H

/* Non-zero if argv asks for the MAVLink link (--mavlink ENDPOINT). */
int tb_mavlink_requested(int argc, char **argv);

/* Runs the board over MAVLink/UDP until SIGINT/SIGTERM; returns the process exit status.
 *   --mavlink udp:HOST:PORT   listen there (PORT 0: any free port, printed on stdout)
 *   --lockstep (default)      each AFSMC_STATE_SAMPLE runs one step, answered by AFSMC_THRUST
 *   --realtime                500 Hz absolute timer steps on the latest sample
 *   --signing-key HEX         64 hex digits: require signed commands, sign every message */
int tb_mavlink_main(int argc, char **argv);

#endif

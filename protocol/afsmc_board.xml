<?xml version="1.0"?>
<!-- MAVLink dialect of the AFSMC thruster board. Standard messages from common.xml carry
     everything a ground station needs (heartbeat, status, parameters, arm/disarm, telemetry,
     actuator output); the three messages below exist only where the float fields of the
     standard ones would lose precision or where lockstep needs a sequence counter.
     Message IDs 54100..54103 collide with nothing in common.xml, ardupilotmega.xml or any
     other dialect that pymavlink ships (checked by tests/test_mavlink_dialect.py). See
     protocol/MAVLINK.md. -->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="MAV_CMD">
      <description>Commands of the board beyond common.xml (value collides with no MAV_CMD of the dialects pymavlink ships).</description>
      <entry value="54100" name="MAV_CMD_AFSMC_CLEAR_COUNTERS" hasLocation="false" isDestination="false">
        <description>Zero the board's and the link's counters (the CAN link's CLEAR_COUNTERS).</description>
        <param index="1">Reserved (0)</param>
      </entry>
    </enum>
    <enum name="AFSMC_BOARD_MODE">
      <description>Mode of the thruster board (the board layer's modes).</description>
      <entry value="0" name="AFSMC_BOARD_MODE_DISARMED"><description>Thrust held at zero; parameters may be written.</description></entry>
      <entry value="1" name="AFSMC_BOARD_MODE_ARMED"><description>Each state sample runs one control step.</description></entry>
      <entry value="2" name="AFSMC_BOARD_MODE_FAILSAFE"><description>Watchdog expired: thrust zero until a new arm.</description></entry>
    </enum>
    <enum name="AFSMC_THRUST_FLAGS" bitmask="true">
      <description>AFSMC_THRUST.flags: what happened in the step (the CAN THRUST frame's flag bits).</description>
      <entry value="1" name="AFSMC_THRUST_FLAG_LIMITED"><description>The board's own thrust limits (board group parameters) clamped u.</description></entry>
      <entry value="2" name="AFSMC_THRUST_FLAG_CORE_SAT"><description>A core saturation counter moved this step.</description></entry>
      <entry value="4" name="AFSMC_THRUST_FLAG_SETPOINT_STALE"><description>The setpoint's seq differs from the state's.</description></entry>
      <entry value="8" name="AFSMC_THRUST_FLAG_FORCED_ZERO"><description>Thrust forced to zero: not armed, failsafe, or no sample/setpoint since arm.</description></entry>
    </enum>
    <enum name="AFSMC_BOARD_FAULT" bitmask="true">
      <description>AFSMC_BOARD_STATUS.faults (the CAN STATUS frame's fault bits).</description>
      <entry value="1" name="AFSMC_BOARD_FAULT_WATCHDOG"><description>The watchdog tripped (FAILSAFE); cleared by ARM and DISARM.</description></entry>
      <entry value="2" name="AFSMC_BOARD_FAULT_CONFIG"><description>The last ARM was refused for the configuration (last_config_status says why).</description></entry>
      <entry value="4" name="AFSMC_BOARD_FAULT_TX"><description>A message could not be sent.</description></entry>
      <entry value="8" name="AFSMC_BOARD_FAULT_RX_OVERFLOW"><description>The receive queue overflowed.</description></entry>
      <entry value="32" name="AFSMC_BOARD_FAULT_SENSOR"><description>Sensor mode: the depth sensor gave no usable conversion for longer than the sensor time-out parameter (FAILSAFE); cleared by ARM and DISARM. (Bit 16 is CAN's bus-off.)</description></entry>
    </enum>
    <enum name="AFSMC_SENSOR_FLAGS" bitmask="true">
      <description>AFSMC_SENSOR_SAMPLE.flags.</description>
      <entry value="1" name="AFSMC_SENSOR_FLAG_ACC_VALID"><description>acc_z holds this period's accelerometer word.</description></entry>
    </enum>
    <enum name="AFSMC_ESC_FLAGS" bitmask="true">
      <description>AFSMC_ESC.flags.</description>
      <entry value="1" name="AFSMC_ESC_FLAG_SATURATED"><description>u was beyond the thrust curve's end: the command is its end.</description></entry>
      <entry value="2" name="AFSMC_ESC_FLAG_BARO_USED"><description>A conversion corrected the estimate this step.</description></entry>
    </enum>
    <enum name="AFSMC_DROP_REASON">
      <description>Why the board dropped an input (board_drop_t; one counter each in AFSMC_BOARD_STATUS, drop_*).</description>
      <entry value="0" name="AFSMC_DROP_REASON_UNKNOWN_ID"><description>A message the board does not take.</description></entry>
      <entry value="1" name="AFSMC_DROP_REASON_BAD_LENGTH"><description>Payload length differs from the protocol's.</description></entry>
      <entry value="2" name="AFSMC_DROP_REASON_OUT_OF_RANGE"><description>A value outside its documented range.</description></entry>
      <entry value="3" name="AFSMC_DROP_REASON_STALE_SEQ"><description>Sequence counter behind the last accepted one.</description></entry>
      <entry value="4" name="AFSMC_DROP_REASON_REPEATED_SEQ"><description>Sequence counter equal to the last accepted one.</description></entry>
      <entry value="5" name="AFSMC_DROP_REASON_UNPAIRED"><description>Half of a split message without its other half (CAN only).</description></entry>
      <entry value="6" name="AFSMC_DROP_REASON_RX_OVERFLOW"><description>Lost before the board saw it (receive queue full).</description></entry>
    </enum>
    <enum name="AFSMC_PARAM_REFUSAL">
      <description>AFSMC_PARAM_REFUSED.reason: why a PARAM_SET (or PARAM_REQUEST_READ) was refused (the CAN PARAM_ACK status codes, and NOT_FINITE).</description>
      <entry value="1" name="AFSMC_PARAM_REFUSAL_UNKNOWN"><description>No parameter of that name or index.</description></entry>
      <entry value="2" name="AFSMC_PARAM_REFUSAL_OUT_OF_RANGE"><description>The value is outside the parameter's range (or its raw word does not fit int32).</description></entry>
      <entry value="3" name="AFSMC_PARAM_REFUSAL_ARMED"><description>Parameter writes are refused while armed.</description></entry>
      <entry value="4" name="AFSMC_PARAM_REFUSAL_NOT_FINITE"><description>The float32 is NaN or infinite.</description></entry>
    </enum>
    <enum name="AFSMC_CMD_DETAIL">
      <description>COMMAND_ACK.result_param2 of MAV_CMD_COMPONENT_ARM_DISARM when the result is ACCEPTED (when DENIED for the configuration, result_param2 is the afsmc_status_t, as CAN's CMD_ACK.detail).</description>
      <entry value="0" name="AFSMC_CMD_DETAIL_DONE"><description>The command changed the mode.</description></entry>
      <entry value="255" name="AFSMC_CMD_DETAIL_ALREADY"><description>ARM while armed: nothing changed (CAN's CMD_ACK result ALREADY).</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="54100" name="AFSMC_STATE_SAMPLE">
      <description>Plant state sample and trajectory setpoint for one control step, fixed point. In lockstep each sample triggers exactly one control step and one AFSMC_THRUST answer.</description>
      <field type="uint64_t" name="time_us" units="us">Simulation (lockstep) or sender time of the sample.</field>
      <field type="uint32_t" name="seq">Sample sequence counter, echoed by AFSMC_THRUST.</field>
      <field type="int32_t" name="depth_um" units="um">Depth z, positive down.</field>
      <field type="int32_t" name="velocity_um_s" units="um/s">Depth rate z'.</field>
      <field type="int32_t" name="z_d_um" units="um">Desired depth z_d.</field>
      <field type="int32_t" name="z_d_dot_um_s" units="um/s">Desired depth rate z_d'.</field>
      <field type="int32_t" name="z_d_ddot_um_s2" units="um/s/s">Desired depth acceleration z_d''.</field>
      <field type="uint8_t" name="target_system">System ID of the board.</field>
      <field type="uint8_t" name="target_component">Component ID of the board.</field>
    </message>
    <message id="54101" name="AFSMC_THRUST">
      <description>Thrust command of the board for one sample, with the controller's internals in fixed point.</description>
      <field type="uint64_t" name="time_us" units="us">time_us of the sample this answers.</field>
      <field type="uint32_t" name="seq">Echoed sample sequence counter.</field>
      <field type="int32_t" name="thrust_uN" units="uN">Thrust command u (the raw word hashed into u_sha256).</field>
      <field type="int32_t" name="s_q4">Sliding variable s in um/s, Q4 (LSB 1/16 um/s).</field>
      <field type="int32_t" name="d_hat_uN" units="uN">Disturbance estimate d^.</field>
      <field type="int32_t" name="k_uN" units="uN">Switching gain K.</field>
      <field type="uint8_t" name="mode" enum="AFSMC_BOARD_MODE">Board mode after the step.</field>
      <field type="uint8_t" name="flags" enum="AFSMC_THRUST_FLAGS" display="bitmask">What happened in the step.</field>
      <field type="uint32_t" name="step">Control steps since arm.</field>
    </message>
    <message id="54102" name="AFSMC_LINK_STATUS">
      <description>Counters of the MAVLink link of the board: every dropped message is counted under one reason. Sent at 1 Hz and on MAV_CMD_REQUEST_MESSAGE.</description>
      <field type="uint32_t" name="rx_ok">Messages accepted.</field>
      <field type="uint32_t" name="rx_bad_crc">Frames with a bad checksum.</field>
      <field type="uint32_t" name="rx_garbage">Bytes outside any frame (garbage, truncated frames).</field>
      <field type="uint32_t" name="rx_unknown_id">Frames with a message ID the board does not handle (its table: firmware/mavlink/mavlink_cfg.h): their CRC cannot be checked.</field>
      <field type="uint32_t" name="rx_other_target">Messages addressed to another system or component.</field>
      <field type="uint32_t" name="rx_unsigned">Unsigned messages refused because signing is required.</field>
      <field type="uint32_t" name="rx_bad_signature">Signed messages with a wrong signature.</field>
      <field type="uint32_t" name="rx_replay">Signed messages with an old timestamp (replays).</field>
      <field type="uint32_t" name="rx_bad_value">Messages with a refused value (out of range, not finite, bad sequence).</field>
      <field type="uint32_t" name="rx_datagrams">Datagrams received.</field>
      <field type="uint32_t" name="tx_datagrams">Datagrams sent.</field>
      <field type="uint32_t" name="steps">Control steps run.</field>
      <extensions/>
      <field type="uint32_t" name="rx_rate_limited">Parameter read requests from a non-peer (with signing: unsigned ones) beyond the rate the board answers (not answered).</field>
      <field type="uint32_t" name="rx_peer_refused">Accepted messages whose sender was not made the peer: the peer is fixed while armed (not a drop).</field>
    </message>
    <message id="54103" name="AFSMC_BOARD_STATUS">
      <description>The board layer's status, counters and realtime timing (the same content as the CAN STATUS, COUNTERS_A..C and TIMING frames). Sent at 1 Hz and on MAV_CMD_REQUEST_MESSAGE.</description>
      <field type="uint32_t" name="board_time_us" units="us">Board clock (sample time in lockstep), mod 2^32.</field>
      <field type="uint32_t" name="drop_unknown_id">Board drops: message not taken.</field>
      <field type="uint32_t" name="drop_bad_length">Board drops: bad length.</field>
      <field type="uint32_t" name="drop_out_of_range">Board drops: value out of range.</field>
      <field type="uint32_t" name="drop_stale_seq">Board drops: sequence counter behind.</field>
      <field type="uint32_t" name="drop_repeated_seq">Board drops: sequence counter repeated.</field>
      <field type="uint32_t" name="drop_unpaired">Board drops: half of a split message.</field>
      <field type="uint32_t" name="drop_rx_overflow">Lost in the receive queue (socket buffer overflow).</field>
      <field type="uint32_t" name="param_rejected">Parameter writes refused.</field>
      <field type="uint32_t" name="cmd_rejected">Commands refused or unsupported.</field>
      <field type="uint32_t" name="watchdog_trips">Watchdog trips.</field>
      <field type="uint32_t" name="setpoint_stale">Steps run with a setpoint of another seq.</field>
      <field type="uint32_t" name="tx_failed">Messages the link could not send.</field>
      <field type="uint32_t" name="rx_ok">Messages accepted by the board.</field>
      <field type="uint32_t" name="steps">Control steps since arm.</field>
      <field type="uint32_t" name="limit_events">Steps the board's thrust limits clamped u.</field>
      <field type="uint32_t" name="sat_events">Core saturation events since arm.</field>
      <field type="uint32_t" name="jitter_max_us" units="us">Realtime: max timer wake-up lateness.</field>
      <field type="uint32_t" name="jitter_mean_us" units="us">Realtime: mean timer wake-up lateness.</field>
      <field type="uint32_t" name="exec_max_us" units="us">Realtime: max control-step execution time.</field>
      <field type="uint32_t" name="overruns">Realtime: periods missed.</field>
      <field type="uint8_t" name="mode" enum="AFSMC_BOARD_MODE">Board mode.</field>
      <field type="uint8_t" name="faults" enum="AFSMC_BOARD_FAULT" display="bitmask">Faults set.</field>
      <field type="uint8_t" name="last_config_status">afsmc_status_t of the last refused ARM (0: none).</field>
      <field type="uint8_t" name="clock_sim">1: lockstep (sample time is the clock), 0: realtime.</field>
      <extensions/>
      <field type="uint32_t" name="baro_rejected">Sensor mode: depth conversions the compensation refused.</field>
      <field type="uint32_t" name="baro_stuck">Sensor mode: depth conversions refused because the pressure word was stuck.</field>
      <field type="uint32_t" name="baro_implausible">Sensor mode: depth conversions refused beyond the gate from the estimate.</field>
      <field type="uint32_t" name="sensor_lost">Sensor mode: ARMED -> FAILSAFE for a lost depth sensor.</field>
    </message>
    <message id="54105" name="AFSMC_SENSOR_SAMPLE">
      <description>Sensor mode (the board's mode parameter = 1, PARAMETERS.md): one control period's raw sensor words and setpoint, instead of AFSMC_STATE_SAMPLE (each mode drops the other's sample, counted as drop_unknown_id). In lockstep it triggers one step (MS5837 compensation, estimator, AFSMC, thrust map), answered by AFSMC_THRUST and AFSMC_ESC with the same seq.</description>
      <field type="uint64_t" name="time_us" units="us">Simulation (lockstep) or sender time of the sample.</field>
      <field type="uint32_t" name="seq">Sample sequence counter, echoed by AFSMC_THRUST and AFSMC_ESC.</field>
      <field type="uint32_t" name="d1">MS5837-30BA D1 (pressure) 24-bit ADC word; 0 with d2 = 0: no conversion ended in this period.</field>
      <field type="uint32_t" name="d2">MS5837-30BA D2 (temperature) 24-bit ADC word.</field>
      <field type="int32_t" name="z_d_um" units="um">Desired depth z_d.</field>
      <field type="int32_t" name="z_d_dot_um_s" units="um/s">Desired depth rate z_d'.</field>
      <field type="int32_t" name="z_d_ddot_um_s2" units="um/s/s">Desired depth acceleration z_d''.</field>
      <field type="int16_t" name="acc_z">Accelerometer z (down) specific force in counts of the estimator's accelerometer LSB parameter.</field>
      <field type="uint8_t" name="flags" enum="AFSMC_SENSOR_FLAGS" display="bitmask">Which words are present.</field>
      <field type="uint8_t" name="target_system">System ID of the board.</field>
      <field type="uint8_t" name="target_component">Component ID of the board.</field>
    </message>
    <message id="54106" name="AFSMC_ESC">
      <description>Sensor mode: the ESC command of the step, sent right after its AFSMC_THRUST.</description>
      <field type="uint64_t" name="time_us" units="us">time_us of the sample this answers.</field>
      <field type="uint32_t" name="seq">Echoed sample sequence counter.</field>
      <field type="uint16_t" name="esc_us" units="us">ESC pulse width, 1100..1900 (neutral 1500).</field>
      <field type="uint8_t" name="flags" enum="AFSMC_ESC_FLAGS" display="bitmask">What happened in the step.</field>
    </message>
    <message id="54104" name="AFSMC_PARAM_REFUSED">
      <description>Sent after the PARAM_VALUE (which holds the value kept) when the board refuses a PARAM_SET, and instead of one for an unknown parameter: the refusal as a code (a STATUSTEXT says it in words for people).</description>
      <field type="uint16_t" name="param_index">Index of the parameter (65535: unknown name).</field>
      <field type="char[16]" name="param_id">Name of the parameter, as in the request.</field>
      <field type="uint8_t" name="reason" enum="AFSMC_PARAM_REFUSAL">Why it was refused.</field>
    </message>
    <message id="54110" name="AFSMC_SIM_TIME">
      <description>Lockstep only: the simulator's clock, the board's own oscillator in simulation. Sent by the host while faults are injected (a faulted link does not carry it): moves the board's clock forward only and runs its watchdog. Never answered. Signed like every message that changes the board's state.</description>
      <field type="uint64_t" name="time_us" units="us">Simulation time.</field>
      <field type="uint8_t" name="target_system">System ID (the board's).</field>
      <field type="uint8_t" name="target_component">Component ID.</field>
    </message>
    <message id="54111" name="AFSMC_TARGET_STATUS">
      <description>Processor in the loop (firmware/hal/cortexm): what the MCU image measures on itself, in ticks of its SysTick. Sent at 1 Hz of SysTick time and at once at every change of the board mode (at ARM: the figures before a run; at DISARM: after it). Under QEMU -icount shift=0 a tick is 1e9 / tick_hz instructions exactly (instructions, never cycles).</description>
      <field type="uint64_t" name="step_ticks_sum">Sum over timed steps of the ticks from a sample frame handed to the MAVLink adapter until its AFSMC_THRUST is written to the UART.</field>
      <field type="uint64_t" name="core_ticks_sum">Sum over calls of the ticks inside afsmc_step (the core alone).</field>
      <field type="uint32_t" name="tick_hz" units="Hz">SysTick clock.</field>
      <field type="uint32_t" name="steps_timed">Control steps timed.</field>
      <field type="uint32_t" name="step_ticks_max">Longest step.</field>
      <field type="uint32_t" name="step_ticks_min">Shortest step.</field>
      <field type="uint32_t" name="core_calls">afsmc_step calls timed.</field>
      <field type="uint32_t" name="core_ticks_max">Longest afsmc_step.</field>
      <field type="uint32_t" name="hist_base_ticks">Lower edge of step_hist's first bin: half the first step timed.</field>
      <field type="uint32_t" name="hist_bin_ticks">Width of a step_hist bin: a sixteenth of the first step timed (at least 1), so that the bins span 0.5 to 1.5 times it.</field>
      <field type="uint32_t" name="timer_backsteps">Self-check at reset: back-to-back timer readings over 4 SysTick reloads that went backwards or jumped by a period or more (0: the timer is monotonic across reloads).</field>
      <field type="uint32_t" name="timer_overhead_ticks_x256">The timer's own cost, measured at reset: the sum over 256 back-to-back readings of the ticks between them (its mean, times 256), to subtract from every timed span.</field>
      <field type="uint16_t[16]" name="step_hist">Steps per bin of step ticks (bin i: hist_base_ticks + [i, i+1) times hist_bin_ticks; the first bin also holds shorter steps, the last longer ones; saturates at 65535).</field>
      <field type="uint32_t" name="stack_hwm_bytes" units="bytes">Stack high-water mark: bytes of the painted stack ever used since reset.</field>
      <field type="uint32_t" name="stack_size_bytes" units="bytes">Stack size (RAM above .bss).</field>
      <field type="uint32_t" name="uart_rx_bytes">Bytes received by the UART.</field>
      <field type="uint32_t" name="uart_tx_bytes">Bytes sent by the UART.</field>
      <field type="uint32_t" name="uart_rx_overruns">Receive overruns flagged by the UART (a byte lost in the hardware).</field>
      <field type="uint32_t" name="uart_ring_drops">Bytes lost because the receive ring was full.</field>
      <field type="uint32_t" name="resyncs">Candidate frames the link refused (bad CRC, bad header), after which the stream framer looked for the next start byte inside them.</field>
      <field type="uint32_t" name="uptime_ms" units="ms">SysTick time since reset.</field>
      <field type="char[16]" name="target">Target name (cortex-m0plus, cortex-m3, cortex-m4).</field>
    </message>
  </messages>
</mavlink>

<?xml version="1.0"?>
<!--
  B2 (Bat Bot) MAVLink 2 dialect.

  Only what no standard message carries is defined here: the flight computer's
  state and the raw fixed-point control telemetry. Everything else uses common.xml
  (HEARTBEAT, PARAM_*, COMMAND_LONG/ACK, FILE_TRANSFER_PROTOCOL, STATUSTEXT,
  ATTITUDE, SCALED_PRESSURE, SERVO_OUTPUT_RAW, HIL_*), so stock tools read most of
  a log without this file.

  Id ranges (checked by tests/protocols/test_dialect.py against pymavlink's all.xml):
    messages  52500-52599   (no dialect bundled with pymavlink uses 52002-59999)
    MAV_CMD   45300-45399   (no bundled dialect uses 43006-60001)
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>52</dialect>
  <enums>
    <enum name="B2_FC_STATE">
      <description>State of the B2 flight computer's state machine (firmware_emulator/state_machine.py).</description>
      <entry value="0" name="B2_FC_STATE_BOOT"><description>Power-on, flash being read.</description></entry>
      <entry value="1" name="B2_FC_STATE_IDLE"><description>No valid reference table is active.</description></entry>
      <entry value="2" name="B2_FC_STATE_REFERENCE_LOADED"><description>A reference table is active; the vehicle may be armed.</description></entry>
      <entry value="3" name="B2_FC_STATE_ARMED"><description>Armed, waiting for the hand-launch acceleration trigger.</description></entry>
      <entry value="4" name="B2_FC_STATE_FLYING"><description>Triggered: following the time-parameterized reference with the PD loop.</description></entry>
      <entry value="5" name="B2_FC_STATE_DONE"><description>End of the reference reached; throttle cut.</description></entry>
      <entry value="6" name="B2_FC_STATE_ABORT"><description>Aborted (pitch or roll limit, disarm in flight, sensor timeout); throttle cut.</description></entry>
    </enum>
    <enum name="B2_FAULT" bitmask="true">
      <description>Latched fault flags of the B2 flight computer.</description>
      <entry value="1" name="B2_FAULT_PITCH_LIMIT"><description>Measured pitch exceeded the abort limit.</description></entry>
      <entry value="2" name="B2_FAULT_SENSOR_TIMEOUT"><description>No sensor sample within the timeout while armed or flying.</description></entry>
      <entry value="4" name="B2_FAULT_UART_OVERRUN"><description>A UART overrun (ORE) occurred.</description></entry>
      <entry value="8" name="B2_FAULT_TX_DROP"><description>Telemetry frames were dropped by the bounded TX queue.</description></entry>
      <entry value="16" name="B2_FAULT_DISARMED_IN_FLIGHT"><description>Disarm commanded while flying.</description></entry>
      <entry value="32" name="B2_FAULT_FLASH"><description>Flash contents failed validation at boot.</description></entry>
      <entry value="64" name="B2_FAULT_ROLL_LIMIT"><description>Measured roll exceeded the abort limit.</description></entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="45300" name="MAV_CMD_B2_ACTIVATE_REFERENCE" hasLocation="false" isDestination="false">
        <description>Activate the staged reference table (uploaded by MAVLink FTP to /ref/staged.b2r). The flight computer checks the .b2r format and its trailer, and that the table's identity (the CRC-32 of its content without the trailer: the value the trailer holds) equals the expected one, then atomically replaces the active table and reports the new identity in B2_FC_STATUS.ref_id. A failed check leaves the previous table active and is answered MAV_RESULT_DENIED with a STATUSTEXT naming the cause. The ground confirms the activation by B2_FC_STATUS.ref_id, not by the ACK alone.</description>
        <param index="1" label="Identity low">Expected identity of the staged table, low 16 bits (0-65535).</param>
        <param index="2" label="Identity high">Expected identity of the staged table, high 16 bits (0-65535).</param>
        <param index="3">Reserved (0)</param>
        <param index="4">Reserved (0)</param>
        <param index="5">Reserved (0)</param>
        <param index="6">Reserved (0)</param>
        <param index="7">Reserved (0)</param>
      </entry>
      <entry value="45301" name="MAV_CMD_B2_CLEAR_FAULTS" hasLocation="false" isDestination="false">
        <description>Clear latched fault flags and leave DONE or ABORT for REFERENCE_LOADED (or IDLE when no table is active). Refused while ARMED or FLYING.</description>
        <param index="1">Reserved (0)</param>
        <param index="2">Reserved (0)</param>
        <param index="3">Reserved (0)</param>
        <param index="4">Reserved (0)</param>
        <param index="5">Reserved (0)</param>
        <param index="6">Reserved (0)</param>
        <param index="7">Reserved (0)</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="52500" name="B2_FC_STATUS">
      <description>Flight computer state, active reference and health counters. Sent at 2 Hz and on every state change.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Board time since boot.</field>
      <field type="uint32_t" name="ref_id">Identity of the active reference table: the CRC-32 of its content without the trailer, the value its trailer holds (0 when none).</field>
      <field type="uint32_t" name="trigger_time_ms" units="ms">Board time at which the launch trigger fired (0 before it has).</field>
      <field type="uint32_t" name="faults" enum="B2_FAULT" display="bitmask">Latched fault flags.</field>
      <field type="uint32_t" name="tx_dropped">Telemetry frames dropped by the bounded TX queue since boot.</field>
      <field type="uint16_t" name="uart_overruns">UART overrun (ORE) events since boot, all UARTs.</field>
      <field type="uint16_t" name="rx_bad_crc">Received frames with a bad CRC since boot.</field>
      <field type="uint16_t" name="rx_bad_signature">Received frames refused for a missing, bad or replayed signature since boot.</field>
      <field type="uint16_t" name="rx_dropped_bytes">Received bytes discarded by the parser since boot.</field>
      <field type="uint8_t" name="state" enum="B2_FC_STATE">State machine state.</field>
      <field type="uint8_t" name="signing">1 when MAVLink 2 signing is required on the telemetry link.</field>
    </message>
    <message id="52501" name="B2_CONTROL">
      <description>Control loop telemetry in the firmware's raw fixed point, one per 100 Hz tick (decimated when the link cannot carry it). Angles, rates, altitudes and errors are Q16.16 (value / 65536 in rad, rad/s, m); servo pulses in microseconds.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Board time of the tick.</field>
      <field type="uint32_t" name="t_ref_ms" units="ms">Time since the launch trigger (0 before it).</field>
      <field type="uint16_t" name="ref_index">Reference sample index in use.</field>
      <field type="int32_t" name="pitch_meas">Measured pitch, Q16.16 rad.</field>
      <field type="int32_t" name="pitch_ref">Reference pitch, Q16.16 rad.</field>
      <field type="int32_t" name="alt_meas">Filtered barometric altitude, Q16.16 m: above the point where it was zeroed at arming; before the first arming, the standard-atmosphere altitude of the pressure read.</field>
      <field type="int32_t" name="alt_ref">Reference altitude, Q16.16 m.</field>
      <field type="int32_t" name="pitch_err">Pitch error (reference - measured), Q16.16 rad.</field>
      <field type="int32_t" name="alt_err">Altitude error (reference - measured), Q16.16 m.</field>
      <field type="int32_t" name="tail_cmd">Commanded tail pitch q_DV after saturation, Q16.16 rad.</field>
      <field type="int32_t" name="tail_rot_cmd">Commanded tail rotation q_RO after saturation, Q16.16 rad.</field>
      <field type="uint16_t" name="servo_left" units="us">Left hindlimb servo pulse width.</field>
      <field type="uint16_t" name="servo_right" units="us">Right hindlimb servo pulse width.</field>
      <field type="uint16_t" name="throttle" units="us">Flapping motor ESC pulse width (1000 off, 2000 full).</field>
      <field type="uint8_t" name="state" enum="B2_FC_STATE">State machine state.</field>
      <field type="uint8_t" name="saturated">1 when the tail command was saturated at a servo limit this tick.</field>
    </message>
    <message id="52502" name="B2_LATERAL">
      <description>The bank loop's telemetry (banked turn) in the firmware's raw fixed point, at 10 Hz (the 100 Hz B2_CONTROL has no room for it within the telemetry link's budget). Angles and rates Q16.16 (value / 65536 in rad, rad/s), wing lengths Q16.16 m, servo pulses in microseconds. Roll is positive right wing down, yaw positive nose right.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Board time of the tick.</field>
      <field type="int32_t" name="roll_meas">Measured roll, Q16.16 rad.</field>
      <field type="int32_t" name="roll_ref">Reference roll, Q16.16 rad (0 without a lateral reference).</field>
      <field type="int32_t" name="yaw_meas">Measured yaw, Q16.16 rad, -pi..pi.</field>
      <field type="int32_t" name="yaw_rel">Heading since the launch trigger (the reference's yaw 0), Q16.16 rad; 0 while the bank loop is not running.</field>
      <field type="int32_t" name="yaw_ref">Reference yaw, Q16.16 rad.</field>
      <field type="int32_t" name="roll_err">Roll error (reference plus the heading correction, minus measured), Q16.16 rad.</field>
      <field type="int32_t" name="yaw_err">Heading error (reference - heading since the trigger), Q16.16 rad.</field>
      <field type="int32_t" name="bank_cmd">Bank demand of the roll PD (tail rotation and fold differential per their gains), Q16.16.</field>
      <field type="int32_t" name="roll_rate">Measured body roll rate (gyro x), Q16.16 rad/s.</field>
      <field type="int32_t" name="fold_r_cmd">Commanded right wing length, Q16.16 m.</field>
      <field type="int32_t" name="fold_l_cmd">Commanded left wing length, Q16.16 m.</field>
      <field type="uint16_t" name="servo_fold_r" units="us">Right wing fold servo pulse width.</field>
      <field type="uint16_t" name="servo_fold_l" units="us">Left wing fold servo pulse width.</field>
      <field type="uint8_t" name="state" enum="B2_FC_STATE">State machine state.</field>
      <field type="uint8_t" name="active">1 when the bank loop ran this tick (FLYING a lateral reference with LAT_ENABLE 1).</field>
    </message>
  </messages>
</mavlink>

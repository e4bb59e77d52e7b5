# Protocol 1.0 control table of MX series servos on 1.0 firmware (MX-28, MX-64, MX-106 T/R/AT/AR).
# Source: ROBOTIS e-Manual https://emanual.robotis.com/docs/en/dxl/mx/mx-64/ (and mx-28/, mx-106/).
# Same layout as the AX table for the items robotd uses; PID gains replace the compliance bytes.
# Drive Mode (10) exists on the MX-106 only, Current / Torque Control (68-71) on MX-64 and MX-106:
# the model files drop what their servo lacks (absent_items).
eeprom_end: 24
items:
  model_number: [0, 2, R]
  firmware_version: [2, 1, R]
  id: [3, 1, RW]
  baud_rate: [4, 1, RW]
  return_delay_time: [5, 1, RW]
  cw_angle_limit: [6, 2, RW]
  ccw_angle_limit: [8, 2, RW]
  temperature_limit: [11, 1, RW]
  min_voltage_limit: [12, 1, RW]
  max_voltage_limit: [13, 1, RW]
  max_torque: [14, 2, RW]
  status_return_level: [16, 1, RW]
  alarm_led: [17, 1, RW]
  shutdown: [18, 1, RW]
  drive_mode: [10, 1, RW]
  multi_turn_offset: [20, 2, RW]
  resolution_divider: [22, 1, RW]
  torque_enable: [24, 1, RW]
  led: [25, 1, RW]
  d_gain: [26, 1, RW]
  i_gain: [27, 1, RW]
  p_gain: [28, 1, RW]
  goal_position: [30, 2, RW]
  moving_speed: [32, 2, RW]
  torque_limit: [34, 2, RW]
  present_position: [36, 2, R]
  present_speed: [38, 2, R]
  present_load: [40, 2, R]
  present_input_voltage: [42, 1, R]
  present_temperature: [43, 1, R]
  registered_instruction: [44, 1, R]
  moving: [46, 1, R]
  lock: [47, 1, RW]
  punch: [48, 2, RW]
  current: [68, 2, RW]
  torque_control_mode_enable: [70, 1, RW]
  goal_torque: [71, 2, RW]
  goal_acceleration: [73, 1, RW]
hardware_error_bits:
  0: input voltage
  1: angle limit
  2: overheating
  3: range
  4: checksum
  5: overload
  6: instruction
baud_codes: {1: 1000000, 3: 500000, 4: 400000, 7: 250000, 9: 200000, 16: 115200, 34: 57600, 103: 19200, 207: 9600, 250: 2250000, 251: 2500000, 252: 3000000}
position_mode: null
# The servo's own speed limit toward its goal in joint mode: Moving Speed (unit
# velocity_unit_rpm, 0 = the motor's maximum without speed control, 1–1023).
speed_item: moving_speed
speed_max_units: 1023
time_based_profile_bit: null
# Instructions: Bulk Read (0x92) is the MX series' multi-servo read on Protocol 1.0 (e-Manual
# Protocol 1.0 page); Protocol 1.0 Sync Read is not answered by MX firmware.
sync_read: false
fast_sync_read: false
bulk_read: true
# Gains (e-Manual "PID Gains (26, 27, 28)", range 0-254): KP = P/8, KI = I·1000/2048,
# KD = D·4/1000. p from 1: 0 holds no position.
gains:
  p: {items: [p_gain], range: [1, 254], unit: "KP = P/8"}
  i: {items: [i_gain], range: [0, 254], unit: "KI = I·1000/2048"}
  d: {items: [d_gain], range: [0, 254], unit: "KD = D·4/1000"}
gain_defaults: {p: 32, i: 0, d: 0}
stiffness_law: p_gain

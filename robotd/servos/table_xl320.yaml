# XL-320 control table: a Protocol 2.0 servo with a small, 1.0-style table of its own (Goal
# Position at 30, 2 bytes, 1024 ticks over 300°; P/I/D Gain at 29/28/27; Torque Limit at 35 and
# the present values one address later than on the AX). item: [address, size, access]
# Source: ROBOTIS e-Manual https://emanual.robotis.com/docs/en/dxl/x/xl320/
# Items below 24 live in EEPROM.
eeprom_end: 24
items:
  model_number: [0, 2, R]
  firmware_version: [2, 1, R]
  id: [3, 1, RW]
  baud_rate: [4, 1, RW]
  return_delay_time: [5, 1, RW]
  cw_angle_limit: [6, 2, RW]
  ccw_angle_limit: [8, 2, RW]
  operating_mode: [11, 1, RW]   # e-Manual "Control Mode": 1 wheel, 2 joint
  temperature_limit: [12, 1, RW]
  min_voltage_limit: [13, 1, RW]
  max_voltage_limit: [14, 1, RW]
  max_torque: [15, 2, RW]
  status_return_level: [17, 1, RW]
  shutdown: [18, 1, RW]
  torque_enable: [24, 1, RW]
  led: [25, 1, RW]
  d_gain: [27, 1, RW]
  i_gain: [28, 1, RW]
  p_gain: [29, 1, RW]
  goal_position: [30, 2, RW]
  moving_speed: [32, 2, RW]
  torque_limit: [35, 2, RW]
  present_position: [37, 2, R]
  present_speed: [39, 2, R]
  present_load: [41, 2, R]
  present_input_voltage: [45, 1, R]
  present_temperature: [46, 1, R]
  registered_instruction: [47, 1, R]
  moving: [49, 1, R]
  hardware_error_status: [50, 1, R]
  punch: [51, 2, RW]
# Hardware Error Status (50), the bits of the e-Manual's Shutdown (18) table.
hardware_error_bits:
  0: overload
  1: overheating
  2: input voltage
# Baud Rate register code -> bits per second (0-3 only).
baud_codes: {0: 9600, 1: 57600, 2: 115200, 3: 1000000}
# Control Mode value for joint (position) mode.
position_mode: 2
# The servo's own speed limit toward its goal in joint mode: Moving Speed (unit 0.111 rpm,
# 0 = the motor's maximum without speed control, 1-1023).
speed_item: moving_speed
speed_max_units: 1023
time_based_profile_bit: null
# Instructions: a Protocol 2.0 device. The e-Manual pages at hand do not say whether XL-320
# firmware answers Sync Read and Bulk Read (the brief says it does not; ROBOTIS's Protocol 2.0
# compatibility table was not at hand): treated as answering neither, so the bus reads it one
# servo at a time. Unsure: check on a real XL-320 before relying on it.
sync_read: false
fast_sync_read: false
bulk_read: false
# Gains (e-Manual "PID Gains (27, 28, 29)", range 0-254, as the MX (1.0)): KP = P/8,
# KI = I·1000/2048, KD = D·4/1000. p from 1: 0 holds no position.
gains:
  p: {items: [p_gain], range: [1, 254], unit: "KP = P/8"}
  i: {items: [i_gain], range: [0, 254], unit: "KI = I·1000/2048"}
  d: {items: [d_gain], range: [0, 254], unit: "KD = D·4/1000"}
gain_defaults: {p: 32, i: 0, d: 0}
stiffness_law: p_gain

# Protocol 1.0 control table of the AX series. item: [address, size, access]
# Source: ROBOTIS e-Manual AX-12A / AX-18A control tables
# (https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/). Items below 24 live in EEPROM.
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
  torque_enable: [24, 1, RW]
  led: [25, 1, RW]
  cw_compliance_margin: [26, 1, RW]
  ccw_compliance_margin: [27, 1, RW]
  cw_compliance_slope: [28, 1, RW]
  ccw_compliance_slope: [29, 1, RW]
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
# Protocol 1.0 has no Hardware Error Status register: these are the status packet's error bits.
hardware_error_bits:
  0: input voltage
  1: angle limit
  2: overheating
  3: range
  4: checksum
  5: overload
  6: instruction
# Baud Rate register: bps = 2000000 / (code + 1).
baud_codes: {1: 1000000, 3: 500000, 4: 400000, 7: 250000, 9: 200000, 16: 115200, 34: 57600, 103: 19200, 207: 9600}
position_mode: null
# The servo's own speed limit toward its goal in joint mode: Moving Speed (unit
# velocity_unit_rpm, 0 = the motor's maximum without speed control, 1–1023).
speed_item: moving_speed
speed_max_units: 1023
time_based_profile_bit: null
# Instructions: Protocol 1.0 has no Sync Read on AX firmware, and the e-Manual's Protocol 1.0
# page gives Bulk Read (0x92) for the MX series only (a ROBOTIS forum answer says AX-12 answers
# it; DynamixelSDK issues #40 and #386 report that it does not: treated as not answered).
sync_read: false
fast_sync_read: false
bulk_read: false
# Gains (e-Manual "Compliance Margin/Slope (26-29)", "Punch (48)"): margin and slope are each
# written to the CW and the CCW item. margin: ticks (0.29°) either side of the goal with no
# torque; slope: ticks over which the torque rises to full past the margin, used as its power of
# two 2…128 (0-3 act as 2, 32-63 as 32, 128-254 as 128); punch: the least torque driven past the
# margin (of 1023). The e-Manual's range for Punch is 0-1023 (the AX factory value is 32).
gains:
  margin: {items: [cw_compliance_margin, ccw_compliance_margin], range: [0, 255], unit: "ticks of 0.29° with no torque"}
  slope: {items: [cw_compliance_slope, ccw_compliance_slope], range: [0, 254], unit: "ticks to full torque, as its power of two 2-128"}
  punch: {items: [punch], range: [0, 1023], unit: "least torque past the margin, of 1023"}
gain_defaults: {margin: 1, slope: 32, punch: 32}
# Holding stiffness inversely proportional to margin + slope (robotd/servos/model.py).
stiffness_law: compliance

# Dynamixel XC330-M288: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xc330-m288/
# (no-load speed and stall torque at 5 V).
name: XC330-M288
model_number: 1240
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 81
stall_torque_nm: 0.93
nominal_voltage: 5.0
gain_defaults: {p: 1100, i: 0, d: 500}
baud_codes: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (as the XL330-M288 (same size, gear 288.35)), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 1100: 885 / (1100/128) = 103 ticks).
sim_armature_kgm2: 0.005
sim_saturation_error_deg: 9.1

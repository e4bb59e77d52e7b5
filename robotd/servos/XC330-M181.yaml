# Dynamixel XC330-M181: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xc330-m181/
# (no-load speed and stall torque at 5 V).
name: XC330-M181
model_number: 1230
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 129
stall_torque_nm: 0.6
nominal_voltage: 5.0
gain_defaults: {p: 1200, i: 0, d: 500}
baud_codes: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (XL330-M288's figure × (180.62/288.4)²), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 1200: 885 / (1200/128) = 94 ticks).
sim_armature_kgm2: 0.002
sim_saturation_error_deg: 8.3

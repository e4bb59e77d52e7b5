# Dynamixel XM540-W150: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xm540-w150/
# (no-load speed and stall torque at 12 V).
name: XM540-W150
model_number: 1130
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 53
stall_torque_nm: 7.3
nominal_voltage: 12.0
gain_defaults: {p: 800, i: 0, d: 0}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (XM540-W270's figure × (152.3/272.5)²), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 800).
sim_armature_kgm2: 0.019
sim_saturation_error_deg: 12.4

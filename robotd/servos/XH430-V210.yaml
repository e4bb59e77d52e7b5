# Dynamixel XH430-V210: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xh430-v210/
# (no-load speed and stall torque at 24 V).
name: XH430-V210
model_number: 1050
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 52
stall_torque_nm: 2.6
nominal_voltage: 24.0
gain_defaults: {p: 800, i: 0, d: 0}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (as the XM430-W210 (gear 212.6)), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 800).
sim_armature_kgm2: 0.016
sim_saturation_error_deg: 12.4

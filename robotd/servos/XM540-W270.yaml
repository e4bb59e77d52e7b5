# Dynamixel XM540-W270: figures from the ROBOTIS e-Manual (no-load speed and stall torque at 12 V).
name: XM540-W270
model_number: 1120
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 30
stall_torque_nm: 10.6
nominal_voltage: 12.0
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia, and the position error at which the default position gain drives the
# motor at full PWM (larger motor, gear 272.5; default P gain 800).
sim_armature_kgm2: 0.06
sim_saturation_error_deg: 12.4

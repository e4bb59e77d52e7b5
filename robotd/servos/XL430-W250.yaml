# Dynamixel XL430-W250: figures from the ROBOTIS e-Manual (no-load speed and stall torque at 12 V).
name: XL430-W250
model_number: 1060
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 61  # at 12 V (57 at the recommended 11.1 V, with 1.4 N·m)
stall_torque_nm: 1.5
nominal_voltage: 12.0
absent_items: [current_limit, goal_current]
renamed_items: {present_current: present_load}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia, and the position error at which the default position gain drives the
# motor at full PWM (smaller motor, gear 258.5; default P gain 640).
sim_armature_kgm2: 0.012
sim_saturation_error_deg: 15.6
# Factory Position P/I/D Gain (e-Manual control table, from memory: not re-checked).
gain_defaults: {p: 640, i: 0, d: 4000}

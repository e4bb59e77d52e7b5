# Dynamixel MX-28(1.0): figures from the ROBOTIS e-Manual (no-load speed and stall torque at 12 V).
name: MX-28(1.0)
model_number: 29
protocol: 1.0
table: p1_mx
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.114
max_speed_rpm: 55
stall_torque_nm: 2.5
nominal_voltage: 12.0
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia, and the position error at which the default position gain drives the
# motor at full PWM (gear 193; P gain 32 (KPP = P/8, PWM 1023)).
sim_armature_kgm2: 0.01
# Items of the shared MX (1.0) table the MX-28 lacks (Drive Mode is MX-106 only; Current and
# Torque Control are MX-64 / MX-106 only).
absent_items: [drive_mode, current, torque_control_mode_enable, goal_torque]
sim_saturation_error_deg: 22.5

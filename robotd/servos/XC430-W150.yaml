# Dynamixel XC430-W150: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xc430-w150/
# (no-load speed and stall torque at 12 V).
name: XC430-W150
model_number: 1070
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 106
stall_torque_nm: 1.6
nominal_voltage: 12.0
# No current sensing: Present Load (0.1 %) at 126, no Current Limit or Goal Current.
absent_items: [current_limit, goal_current]
renamed_items: {present_current: present_load}
gain_defaults: {p: 460, i: 0, d: 0}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (XL430-W250's figure × (159.59/258.5)²), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 460: 885 / (460/128) = 246 ticks).
sim_armature_kgm2: 0.0046
sim_saturation_error_deg: 21.6

# Dynamixel XC430-W240: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xc430-w240/
# (no-load speed and stall torque at 12 V).
name: XC430-W240
model_number: 1080
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 70
stall_torque_nm: 1.9
nominal_voltage: 12.0
# No current sensing: Present Load (0.1 %) at 126, no Current Limit or Goal Current.
absent_items: [current_limit, goal_current]
renamed_items: {present_current: present_load}
gain_defaults: {p: 700, i: 0, d: 0}
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (XL430-W250's figure × (245.22/258.5)²), and the position error at which the default
# position gain drives the motor at full PWM (default P gain 700: 885 / (700/128) = 162 ticks).
sim_armature_kgm2: 0.011
sim_saturation_error_deg: 14.2

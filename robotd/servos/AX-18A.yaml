# Dynamixel AX-18A: figures from the ROBOTIS e-Manual (no-load speed and stall torque at 12 V).
name: AX-18A
model_number: 18
protocol: 1.0
table: p1_ax
resolution_ticks: 1024      # ticks over resolution_span_deg
resolution_span_deg: 300
center_ticks: 512          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 1023
velocity_unit_rpm: 0.111
max_speed_rpm: 97
stall_torque_nm: 1.8
nominal_voltage: 12.0
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia, and the position error at which the default position gain drives the
# motor at full PWM (gear 177; compliance slope 32 (32 ticks of 0.29°)).
sim_armature_kgm2: 0.005
sim_saturation_error_deg: 9.4

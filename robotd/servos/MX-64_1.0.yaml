# Dynamixel MX-64(1.0): figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/mx/mx-64/
# (no-load speed and stall torque at 12 V).
name: MX-64(1.0)
model_number: 310
protocol: 1.0
table: p1_mx
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.114
max_speed_rpm: 63
stall_torque_nm: 6.0
nominal_voltage: 12.0
# Items of the shared MX (1.0) table the MX-64 lacks (Drive Mode is MX-106 only).
absent_items: [drive_mode]
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (as the MX-64(2.0): same motor and gear 200), and the position error at which the default
# position gain drives the motor at full PWM (P gain 32 (KP = P/8, PWM 1023), as the MX-28(1.0)).
sim_armature_kgm2: 0.02
sim_saturation_error_deg: 22.5

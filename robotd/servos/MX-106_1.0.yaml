# Dynamixel MX-106(1.0): figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/mx/mx-106/
# (no-load speed and stall torque at 12 V).
name: MX-106(1.0)
model_number: 320
protocol: 1.0
table: p1_mx
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.114
max_speed_rpm: 45
stall_torque_nm: 8.4
nominal_voltage: 12.0
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (as the MX-106(2.0): same motor and gear 225), and the position error at which the default
# position gain drives the motor at full PWM (P gain 32 (KP = P/8, PWM 1023), as the MX-28(1.0)).
sim_armature_kgm2: 0.03
sim_saturation_error_deg: 22.5

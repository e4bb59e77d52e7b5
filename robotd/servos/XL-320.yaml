# Dynamixel XL-320: figures from the ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/x/xl320/
# (no-load speed and stall torque at 7.4 V).
name: XL-320
model_number: 350
protocol: 2.0
table: xl320
resolution_ticks: 1024      # ticks over resolution_span_deg
resolution_span_deg: 300
center_ticks: 512          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 1023
velocity_unit_rpm: 0.111
max_speed_rpm: 114
stall_torque_nm: 0.39
nominal_voltage: 7.4
# Simulation (robotd/bus/sim), documented approximations, not datasheet figures:
# reflected rotor inertia (small cored motor, gear 238: a rough figure, not measured), and the position error at which the default
# position gain drives the motor at full PWM (UNSURE: the e-Manual equates P gain 32 with Compliance Slope 32, i.e. 32 ticks of 0.29° as on the AX; the MX (1.0) reading, 1023/(P/8) ticks, would give 75°).
sim_armature_kgm2: 0.003
sim_saturation_error_deg: 9.4

# Dynamixel XL330-M077: figures from the ROBOTIS e-Manual (no-load speed and stall torque at 5 V).
name: XL330-M077
model_number: 1190
protocol: 2.0
table: x_series
resolution_ticks: 4096      # ticks over resolution_span_deg
resolution_span_deg: 360
center_ticks: 2048          # joint angle 0 (before offset/direction)
position_min_ticks: 0
position_max_ticks: 4095
velocity_unit_rpm: 0.229
max_speed_rpm: 383
stall_torque_nm: 0.228
nominal_voltage: 5.0

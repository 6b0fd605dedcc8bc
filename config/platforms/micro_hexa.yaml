# Flexbot micro hexacopter: the seed's second platform (ch. 4): "flight controller board and
# motors similar to the first one, but two extra actuators and a bigger battery". Estimates
# scaled from the micro quadcopter (same motors and props) and the Crazyflie 2.0
# identification (J. Foerster, ETH Zurich, 2015); `sources` says how.
name: micro_hexa
description: Flexbot micro hexacopter (brushed coreless motors, 55 mm props, 1S), hexa frame
frame: hexa
mass_kg: 0.060
inertia_kg_m2: [6.9e-5, 6.9e-5, 1.2e-4]
arm_length_m: 0.065
thrust_coefficient_n_s2: 1.49e-8
torque_coefficient_n_m_s2: 1.09e-10
motor_time_constant_s: 0.05
max_rotor_speed_rad_s: 3665.0
linear_drag_n_s_m: [0.015, 0.015, 0.02]
body_size_m: [0.185, 0.185, 0.03]
flight_controller:
  angle_p_1_s: [6.0, 6.0, 3.0]
  rate_p_1_s: [20.0, 20.0, 10.0]
  rate_i_1_s2: [10.0, 10.0, 5.0]
  rate_d: [0.0, 0.0, 0.0]
  max_rate_rad_s: [4.0, 4.0, 3.0]
  rate_integral_limit_rad: [0.5, 0.5, 0.5]
sources:
  mass_kg: "estimate: micro quad (40 g) + two motors and props (~8 g) + a bigger 1S battery and frame (~12 g)"
  inertia_kg_m2: "estimate: Crazyflie 2.0 inertia (Foerster 2015) scaled by m L^2 (x4.1)"
  arm_length_m: "estimate: 130 mm motor-to-motor across the frame"
  thrust_coefficient_n_s2: "same motors and props as micro_quad (seed ch. 4)"
  torque_coefficient_n_m_s2: "same motors and props as micro_quad"
  motor_time_constant_s: "same motors as micro_quad"
  max_rotor_speed_rad_s: "same motors as micro_quad"
  linear_drag_n_s_m: "estimate: scaled with frontal area from micro_quad"
  body_size_m: "arm tip to arm tip plus prop radius (collision box)"
  flight_controller: "same design as micro_quad (the gains are bandwidths; the FC multiplies by the inertia)"

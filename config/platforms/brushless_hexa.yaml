# 3D-printed brushless hexacopter: the seed's fourth platform (ch. 4), the hexacopter
# counterpart of brushless_quad: a 350 mm hexa frame with 2204 motors, 6x4.5" props and a
# 3S battery. Estimates from component masses and the propeller momentum model; `sources`
# says how.
name: brushless_hexa
description: 3D-printed 350 mm brushless hexacopter (2204 motors, 6" props, 3S, camera)
frame: hexa
mass_kg: 0.95
inertia_kg_m2: [4.7e-3, 5.8e-3, 1.01e-2]
arm_length_m: 0.175
thrust_coefficient_n_s2: 1.67e-6
torque_coefficient_n_m_s2: 2.0e-8
motor_time_constant_s: 0.035
max_rotor_speed_rad_s: 1700.0
linear_drag_n_s_m: [0.15, 0.15, 0.20]
body_size_m: [0.50, 0.50, 0.08]
flight_controller:
  angle_p_1_s: [6.0, 6.0, 3.0]
  rate_p_1_s: [22.0, 22.0, 10.0]
  rate_i_1_s2: [12.0, 12.0, 5.0]
  rate_d: [0.0, 0.0, 0.0]
  max_rate_rad_s: [4.0, 4.0, 3.0]
  rate_integral_limit_rad: [0.5, 0.5, 0.5]
sources:
  mass_kg: "estimate from parts: PLA frame 220 g, 6x 2204 motor 28 g, 6x ESC 8 g, FC + receiver 30 g, camera + transmitter 40 g, 3S 2200 mAh 180 g, wiring and props 80 g"
  inertia_kg_m2: "estimate: six 40 g motor/prop/ESC point masses at the arm tips plus a 0.71 kg 180x120x60 mm central box"
  arm_length_m: "350 mm motor-to-motor across the frame"
  thrust_coefficient_n_s2: "momentum model with C_T ~ 0.10 for a 6x4.5 prop, D = 0.152 m: k_f = C_T rho D^4 / (4 pi^2)"
  torque_coefficient_n_m_s2: "k_m / k_f = D C_P / (2 pi C_T) = 12 mm with C_P ~ 0.05"
  motor_time_constant_s: "estimate: 2204-class brushless motor with a 6 inch prop, 25-45 ms"
  max_rotor_speed_rad_s: "~16000 rpm loaded for 2204 2300 KV on 3S with a 6 inch prop"
  linear_drag_n_s_m: "estimate: about 2 % of the weight at 1 m/s"
  body_size_m: "arm tip to arm tip plus prop radius (collision box)"
  flight_controller: "rate loop for a 35 ms motor lag: w_n = sqrt(22/0.035) = 25 rad/s, damping 0.57"

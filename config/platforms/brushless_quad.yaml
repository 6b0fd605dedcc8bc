# 3D-printed brushless quadcopter: the seed's third platform (ch. 4: frames "totally designed
# and 3D printed", DC motors replaced by brushless motors with speed controllers, props
# enlarged to match, bigger battery, camera on board). The seed gives no numbers; this is a
# 250-class X quad with 2204 2300 KV motors, 5x4.5" props and a 3S battery. Estimates from
# component masses and the propeller momentum model; `sources` says how.
name: brushless_quad
description: 3D-printed 250-class brushless quad (2204 motors, 5" props, 3S, camera), X frame
frame: quad_x
mass_kg: 0.55
inertia_kg_m2: [1.3e-3, 1.9e-3, 3.0e-3]
arm_length_m: 0.125
thrust_coefficient_n_s2: 8.0e-7
torque_coefficient_n_m_s2: 8.1e-9
motor_time_constant_s: 0.03
max_rotor_speed_rad_s: 2100.0
linear_drag_n_s_m: [0.10, 0.10, 0.15]
body_size_m: [0.30, 0.30, 0.06]
flight_controller:
  angle_p_1_s: [7.0, 7.0, 3.0]
  rate_p_1_s: [25.0, 25.0, 12.0]
  rate_i_1_s2: [15.0, 15.0, 6.0]
  rate_d: [0.0, 0.0, 0.0]
  max_rate_rad_s: [5.0, 5.0, 3.0]
  rate_integral_limit_rad: [0.5, 0.5, 0.5]
sources:
  mass_kg: "estimate from parts: PLA frame 120 g, 4x 2204 motor 28 g, 4x ESC 8 g, FC + receiver 30 g, camera + transmitter 40 g, 3S 1300 mAh 110 g, wiring and props 50 g"
  inertia_kg_m2: "estimate: four 35 g motor/prop/ESC point masses at the arm tips plus a 0.41 kg 150x60x50 mm central box"
  arm_length_m: "250 mm motor-to-motor diagonal (250 class)"
  thrust_coefficient_n_s2: "momentum model T = C_T rho n^2 D^4 with C_T ~ 0.10 for a 5x4.5 prop (typical static coefficient), D = 0.127 m: k_f = C_T rho D^4 / (4 pi^2)"
  torque_coefficient_n_m_s2: "k_m / k_f = D C_P / (2 pi C_T) = 10 mm with C_P ~ 0.05"
  motor_time_constant_s: "estimate: 2204-class brushless motor with ESC, 20-40 ms"
  max_rotor_speed_rad_s: "2300 KV x 11.1 V = 25500 rpm unloaded, ~20000 rpm loaded"
  linear_drag_n_s_m: "estimate: about 2 % of the weight at 1 m/s"
  body_size_m: "arm tip to arm tip plus prop radius (collision box)"
  flight_controller: "rate loop for a 30 ms motor lag: w_n = sqrt(25/0.03) = 29 rad/s, damping 0.58; angle loop 4x slower"

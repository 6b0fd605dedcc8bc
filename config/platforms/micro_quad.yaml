# Flexbot micro quadcopter: the seed's first platform (ch. 4), flown in the seed's "+"
# configuration (ch. 1.3.1: front/rear rotors clockwise, lateral rotors counter-clockwise).
# 3D-printed frame, brushed coreless DC motors, 1S LiPo. No identification of the vehicle
# is published; every number is an estimate, mostly scaled from the Crazyflie 2.0, a
# similar brushed micro quad that has been identified (J. Foerster, "System Identification
# of the Crazyflie 2.0 Nano Quadrocopter", ETH Zurich, 2015). `sources` says how.
name: micro_quad
description: Flexbot micro quadcopter (brushed coreless motors, 55 mm props, 1S), "+" frame
frame: quad_plus
mass_kg: 0.040
inertia_kg_m2: [2.7e-5, 2.7e-5, 4.8e-5]
arm_length_m: 0.050
thrust_coefficient_n_s2: 1.49e-8
torque_coefficient_n_m_s2: 1.09e-10
motor_time_constant_s: 0.05
max_rotor_speed_rad_s: 3665.0
linear_drag_n_s_m: [0.010, 0.010, 0.015]
body_size_m: [0.155, 0.155, 0.03]
flight_controller:
  angle_p_1_s: [6.0, 6.0, 3.0]
  rate_p_1_s: [20.0, 20.0, 10.0]
  rate_i_1_s2: [10.0, 10.0, 5.0]
  rate_d: [0.0, 0.0, 0.0]
  max_rate_rad_s: [4.0, 4.0, 3.0]
  rate_integral_limit_rad: [0.5, 0.5, 0.5]
sources:
  mass_kg: "estimate: Crazyflie 2.0 is 27-30 g (Foerster 2015); a 3D-printed PLA frame, 8.5 mm motors and a larger 1S battery add ~10 g"
  inertia_kg_m2: "estimate: Crazyflie 2.0 identified diag(16.6, 16.6, 29.3) e-6 kg m^2 at 29 g, 46 mm arms, scaled by m L^2 (x1.63)"
  arm_length_m: "estimate: micro frame, 100 mm motor-to-motor"
  thrust_coefficient_n_s2: "estimate: ~20 g (0.20 N) static thrust per 8.5x20 mm coreless motor with a 55 mm prop on 1S at full speed, k_f = 0.20 N / w_max^2"
  torque_coefficient_n_m_s2: "estimate: k_m/k_f = 7.3 mm, the Crazyflie's identified 6.0 mm (Foerster 2015) scaled by prop diameter 55/45"
  motor_time_constant_s: "estimate: brushed coreless motor with a small prop, 30-60 ms step response"
  max_rotor_speed_rad_s: "estimate: ~35000 rpm loaded for an 8520 coreless motor on 1S"
  linear_drag_n_s_m: "estimate: about 2.5 % of the weight at 1 m/s, a typical figure for micro quads"
  body_size_m: "arm tip to arm tip plus prop radius (collision box)"
  flight_controller: "rate loop designed for the motor lag: closed-loop tau s^2 + s + k_p = 0 gives w_n = sqrt(k_p/tau) = 20 rad/s, damping 0.5; angle loop 3x slower"

name: gear_pair_torsional
description: >
  One-DOF torsional spur gear pair with backlash and time-varying mesh stiffness, in the
  dimensionless quadratic form of thesis eq. 29: x = transmission error / half backlash,
  time scaled by omega_n = sqrt(k_m0/m_eq), omega = mesh frequency / omega_n.
  Data (thesis Table 1): z = 50/50, module 3 mm, pressure angle 20 deg -> base radius
  R = 0.07048 m; J = 0.0015 kg m^2 -> m_eq = J/(2 R^2) = 0.1510 kg; c_m = 950 kg/s.
  Our choices: face width 15 mm and ISO 6336 c_gamma ~ 20 N/(mm um) -> k_m0 = 3.0e8 N/m,
  omega_n = 44573 rad/s, zeta = c_m/(2 m_eq omega_n) = 0.0706; backlash 20 um; output torque
  100 N m -> F = T/(R k_m0 x_b/2) = 0.473. Mesh stiffness: a single/double tooth contact
  rectangular wave (contact ratio 1.7, so double contact over d = 0.7 of the mesh period,
  single-contact stiffness 0.6 of double), mean-normalised and truncated to 8 harmonics:
  k(t)/k_m0 = 1 + sum_j dk*sin(j*pi*d)/(j*pi) cos(j omega t), dk = 2(k_d-k_s)/k_m0 = 0.9091.
  Smoothed backlash (eq. 25) with eta = 0.05.
parameters:
  zeta: 0.0706
  F: 0.473
  eta: 0.05
  d: 0.7
  dk: 0.9091
  omega: 0.3
equations:
  x: "x' = y"
  y: "y' = F - 2*zeta*y - v*x - 0.5*v*v1 + 0.5*v*v2"
  v: "0 = v - 1 - dk/pi*(sin(pi*d)*cos(omega*t) + sin(2*pi*d)/2*cos(2*omega*t)
        + sin(3*pi*d)/3*cos(3*omega*t) + sin(4*pi*d)/4*cos(4*omega*t)
        + sin(5*pi*d)/5*cos(5*omega*t) + sin(6*pi*d)/6*cos(6*omega*t)
        + sin(7*pi*d)/7*cos(7*omega*t) + sin(8*pi*d)/8*cos(8*omega*t))"
  v1: "0 = v1*v1 - (x - 1)**2 - 4*eta**2"
  v2: "0 = v2*v2 - (x + 1)**2 - 4*eta**2"
harmonics: 30
initial_guess: {x: 1.47, v: 1.0}
definitions:            # explicit definitions: start guesses, and the time integrator's elimination
  v1: "sqrt((x - 1)**2 + 4*eta**2)"
  v2: "sqrt((x + 1)**2 + 4*eta**2)"
continuation: {parameter: omega, start: 0.3, end: 1.5}

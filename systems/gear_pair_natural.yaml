name: gear_pair_natural
description: >
  The torsional gear pair of gear_pair.yaml written naturally, thesis eq. 26: second order, the
  smoothed backlash as deadzone(x, 1, eta) (eq. 25) and the mesh stiffness multiplying it.
  `anm recast` derives the quadratic form of eq. 29 (two square-root auxiliaries).
parameters:
  zeta: 0.0706
  F: 0.473
  eta: 0.05
  d: 0.7
  dk: 0.9091
  omega: 0.3
equations:
  x: "x'' = F - 2*zeta*x' - (1 + dk/pi*(sin(pi*d)*cos(omega*t) + sin(2*pi*d)/2*cos(2*omega*t)
        + sin(3*pi*d)/3*cos(3*omega*t) + sin(4*pi*d)/4*cos(4*omega*t)
        + sin(5*pi*d)/5*cos(5*omega*t) + sin(6*pi*d)/6*cos(6*omega*t)
        + sin(7*pi*d)/7*cos(7*omega*t) + sin(8*pi*d)/8*cos(8*omega*t)))*deadzone(x, 1, eta)"
harmonics: 30
initial_guess: {x: 1.47}
continuation: {parameter: omega, start: 0.3, end: 1.5}

name: duffing_two_tone
description: Duffing oscillator x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t) + F2 cos(omega2 t), forced at two incommensurate frequencies (omega2 = sqrt 2); its quasi-periodic responses continued in omega
parameters: {zeta: 0.05, gamma: 0.1, F: 0.18, F2: 0.1, omega: 0.5, omega2: 1.4142135623730951}
equations:
  x: "x'' = -2*zeta*x' - x - gamma*x**3 + F*cos(omega*t) + F2*cos(omega2*t)"
harmonics: 7
quasi_periodic: {frequency: omega2, harmonics: 5}   # the box |k1| <= 7, |k2| <= 5
continuation: {parameter: omega, start: 0.5, end: 1.6}

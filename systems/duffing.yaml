name: duffing
description: forced Duffing oscillator x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t)
parameters: {zeta: 0.05, gamma: 0.1, F: 0.18, omega: 0.5}
equations:
  x: "x' = v"
  v: "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)"
  r: "0 = r - x*x"
harmonics: 7
continuation: {parameter: omega, start: 0.5, end: 1.6}

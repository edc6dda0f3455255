name: forced_vanderpol
description: forced van der Pol oscillator x'' - mu (1 - x^2) x' + x = F cos(omega t); its periodic branch loses stability at two Neimark-Sacker points, where tori (quasi-periodic solutions) are born
parameters: {mu: 0.4, F: 0.6, omega: 0.5}
equations:
  x: "x'' = mu*(1 - x**2)*x' - x + F*cos(omega*t)"
harmonics: 15
continuation: {parameter: omega, start: 0.5, end: 2.0}

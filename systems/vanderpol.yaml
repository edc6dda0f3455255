name: vanderpol
description: van der Pol oscillator x'' - mu (1 - x^2) x' + x = 0, its limit cycle continued in mu
autonomous: true            # omega is an unknown; its value below is the first guess
parameters: {mu: 0.2, omega: 1.0}
equations:
  x: "x'' = mu*(1 - x**2)*x' - x"
harmonics: 50
initial_guess: {x: {c1: 2.0}}
continuation: {parameter: mu, start: 0.2, end: 3.0}

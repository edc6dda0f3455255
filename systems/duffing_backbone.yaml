name: duffing_backbone
description: >
  Backbone curve (nonlinear normal mode) of the conservative Duffing oscillator
  x'' + x + gamma x^3 = 0: the unfolding damping -eps*x' with `free: eps` makes eps an unknown
  (it stays zero) fixed with a phase condition, and omega is continued.
free: eps
parameters: {gamma: 0.5, eps: 0.0, omega: 1.05}
equations:
  x: "x'' = -x - gamma*x**3 - eps*x'"
harmonics: 15
initial_guess: {x: {c1: 0.37}}     # first-order backbone: A = sqrt(4/3 (omega^2 - 1)/gamma)
continuation: {parameter: omega, start: 1.05, end: 2.0}

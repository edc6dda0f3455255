name: nlvib_2dof
description: >
  Forced, damped two-DOF chain with cubic springs (the benchmark of NLvib's example on
  Neimark-Sacker bifurcations): masses [1, 0.05], springs [1, 0.0453] (ground-m1, m1-m2),
  dampers [0.002, 0.013], cubic springs 1 on x1 and 0.0042 on x1 - x2, force 0.11 cos(omega t)
  on m1. The response has two folds and two Neimark-Sacker points.
parameters: {m2: 0.05, k1: 1.0, k2: 0.0453, d1: 0.002, d2: 0.013, knl1: 1.0, knl2: 0.0042,
             F: 0.11, omega: 0.8}
equations:
  x1: "x1'' = F*cos(omega*t) - d1*x1' - d2*(x1' - x2') - k1*x1 - k2*(x1 - x2) - knl1*x1**3
         - knl2*(x1 - x2)**3"
  x2: "x2'' = (-d2*(x2' - x1') - k2*(x2 - x1) + knl2*(x1 - x2)**3)/m2"
harmonics: 15
continuation: {parameter: omega, start: 0.8, end: 1.4}

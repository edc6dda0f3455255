name: table67_ten_gears_loaded
description: >
  The ten-gear train of thesis Tables 6-7 (ch. 4.3.3, fig. 36; table67_ten_gears.yaml) under
  steady loads, for harmonic balance: T_e7 = T_e10 = -20 N m (our choice; the thesis' loads of
  eq. 63 fluctuate at 30 Hz with zero mean, reversing the flanks: time integration's).  The period is
  the mesh period (all nine meshes share the mesh frequency, 25 x the speed of g1).  Gear 1
  driven by the speed controller of eq. 60 (k_c = 2000 N m/rad, c_c = 2 N m s/rad, our
  choices); Rayleigh alpha = 5 1/s, beta = 8e-5 s; backlash 115 um.
model: torsional
harmonics: 16
fundamental: mesh
speed: {gear: g1, rpm: [1000, 3000]}
damping: {alpha: 5, beta: 8.0e-5}
gears:
  g1: {mass: 0.12, inertia: 8.49e-05, teeth: 25, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g2: {mass: 0.181, inertia: 0.00016, teeth: 32, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g3: {mass: 0.243, inertia: 0.000107, teeth: 17, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g4: {mass: 0.45, inertia: 0.000802, teeth: 36, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g5: {mass: 0.46, inertia: 0.00025, teeth: 22, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g6: {mass: 0.27, inertia: 0.00018, teeth: 26, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g7: {mass: 0.212, inertia: 0.000175, teeth: 20, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g8: {mass: 0.283, inertia: 0.00052, teeth: 34, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g9: {mass: 0.37, inertia: 0.00023, teeth: 25, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g10: {mass: 0.099, inertia: 5.1e-05, teeth: 21, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
meshes:
  - gears: [g1, g2]
    stiffness: {min: 2.691e+07, max: 4.08e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g2, g3]
    stiffness: {min: 1.738e+07, max: 2.68e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g3, g4]
    stiffness: {min: 5.24e+07, max: 7.73e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g4, g5]
    stiffness: {min: 1.738e+07, max: 2.68e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g5, g6]
    stiffness: {min: 1.089e+08, max: 1.407e+08, terms: 8}
    backlash: 115.0e-6
  - gears: [g6, g7]
    stiffness: {min: 7.12e+07, max: 1.0275e+08, terms: 8}
    backlash: 115.0e-6
  - gears: [g4, g8]
    stiffness: {min: 5.244e+07, max: 7.233e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g8, g9]
    stiffness: {min: 5.18e+07, max: 6.978e+07, terms: 8}
    backlash: 115.0e-6
  - gears: [g9, g10]
    stiffness: {min: 4.605e+07, max: 7.406e+07, terms: 8}
    backlash: 115.0e-6
links:
  - {gears: [g1, motor], stiffness: 2000, damping: 2.0}     # eq. 60
torques:                      # steady loads (our choice): eq. 63's 30 Hz fluctuation with
  g7: {mean: -20}             # zero mean reverses the flanks (rattle): time integration's
  g10: {mean: -20}

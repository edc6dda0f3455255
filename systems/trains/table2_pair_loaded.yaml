name: table2_pair_loaded
description: >
  The Table 2 pair loaded by 10 N m on gear 2 (our choice: it keeps the flanks in contact, where
  the thesis' unloaded pair rattles), with the thesis' 30 Hz acceleration fluctuation of gear 1:
  the mesh frequency and 30 Hz are unrelated, so its responses are quasi-periodic (harmonics2).
  Otherwise the single gear pair of thesis Table 2 (rattle study, ch. 4.3.1.1): gear 1
  driven at 1000 rpm with the acceleration fluctuation of eq. 58 (A = 1000 rad/s^2, 30 Hz,
  after 0.3 s); Rayleigh alpha = 5 1/s, beta = 8e-5 s; backlash 115 um.  Mesh stiffness from the
  Table's max/min as a single/double contact wave (contact ratio from the geometry, 8 terms).
  Our choice: the kinematic drive is a stiff link (1e6 N m/rad, 2 N m s/rad) to the motor.
model: torsional
harmonics: 200           # of the shaft: 8 of the mesh (the balance solves those alone)
harmonics2: 5             # of the 30 Hz fluctuation (|k2| <= 5)
speed: {gear: g1, rpm: [1000, 3000]}
damping: {alpha: 5, beta: 8.0e-5}
gears:
  g1: {mass: 0.12, inertia: 8.49e-05, teeth: 25, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
  g2: {mass: 0.181, inertia: 0.00016, teeth: 32, module: 3.0e-3, pressure_angle: 20,
        bearing: {stiffness: 2e+08}}
meshes:
  - gears: [g1, g2]
    stiffness: {min: 2.691e+07, max: 4.08e+07, terms: 8}
    backlash: 115.0e-6
links:      # the kinematic drive of gear 1 (1000 rpm) as a stiff link to the motor, whose
            # angle fluctuates after 0.3 s: theta_p'' = A sin(2 pi f_a t), eq. 58
  - gears: [g1, motor]
    stiffness: 1.0e+6
    damping: 2.0
    motion: {acceleration: 1000, frequency: 30}
torques:
  g2: {mean: 10}            # the load (our choice), N m

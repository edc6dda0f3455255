name: table1_pair_ripple
description: >
  The Table 1 pair with a torque ripple of 10 % at 100 Hz on its output (an electric machine on
  a 50 Hz supply pulsates at twice the line frequency, whatever the speed): two unrelated
  frequencies, the mesh's and 100 Hz, so its responses are quasi-periodic. Otherwise the
  spur gear pair of thesis Table 1 (z = 50/50, module 3 mm, pressure angle 20 deg, J = 0.0015
  kg m^2, m = 1.11 kg, bearings 2e8 N/m and 300 N s/m, mesh damping 950 N s/m, torsional
  spring of gear 1 to the motor 1000 N m/rad and 0.1 N m s/rad).  What Table 1 does not give is
  our choice: mesh stiffness by ISO 6336-1 method B with face width 20 mm (single pair
  2.88e8 N/m, mean 4.52e8 N/m, contact ratio 1.755) as a single/double contact wave truncated
  to 8 harmonics (fig. 19); backlash 20 um; output torque 200 N m on gear 2.
model: torsional
fundamental: mesh         # omega = the mesh frequency (every excitation is one of its harmonics)
harmonics2: 4             # of the 100 Hz ripple (|k2| <= 4)
harmonics: 16             # of the mesh frequency. The thesis' setting, 400 of the shaft speed,
                          # is fundamental: shaft + harmonics: 400 (= 8 mesh harmonics: with the
                          # backlash's auxiliaries at 8 too, a spurious loop near 3400 rpm; at
                          # their default 3 x 8 the folds of 16; docs/method.md)
smoothing: 0.02           # eta of eq. 25, relative to half the backlash
speed: {gear: g1, rpm: [1000, 12000]}
gears:
  g1: {mass: 1.11, inertia: 0.0015, teeth: 50, module: 3.0e-3, pressure_angle: 20,
       bearing: {stiffness: 2.0e+8, damping: 300}}
  g2: {mass: 1.11, inertia: 0.0015, teeth: 50, module: 3.0e-3, pressure_angle: 20,
       bearing: {stiffness: 2.0e+8, damping: 300}}
meshes:
  - gears: [g1, g2]
    stiffness: {iso6336: {face_width: 0.020}, terms: 8}
    backlash: 20.0e-6
    damping: 950
links:
  - {gears: [g1, motor], stiffness: 1000, damping: 0.1}
torques:
  g2: {mean: 200, amplitude: 20, frequency: 100}

# Swashplate axial piston pump of the thesis' appendix A: 9 pistons, 100 cm^3/rev.
# The thesis withholds the pump's parameters (confidentiality); the values below are chosen
# for a pump of this size and documented in docs/pump.md.  SI units unless a key says otherwise.
name: axial_piston_9
description: >
  Nine-piston swashplate pump, 100 cm^3/rev, delivering through a 1 m flexible hose into a
  valve block and a servo-controlled outlet orifice (thesis appendix A, eqs. 86-88).
pistons: 9
displacement_cm3: 100.0        # per revolution; sets the swashplate angle
piston_diameter: 0.022         # m
pitch_radius: 0.042            # m, piston circle
dead_volume: 1.0e-5            # m^3, chamber volume at the top dead centre
fluid:
  density: 850.0               # kg/m^3
  bulk_modulus: 1.6e9          # Pa, eq. 86's K
  viscosity: 46.0e-6           # m^2/s, kinematic (ISO VG 46 at 40 C)
orifice:                       # eq. 88
  discharge: 0.7               # alpha_d
  transition_flow: 5.0e-4      # m^3/s, q_t: laminar below, turbulent (sqrt) above
# Valve plate: opening area [mm^2] against the chamber angle [deg], piecewise linear,
# 0 deg = bottom dead centre (largest volume); delivery over 0-180 deg, suction over 180-360.
# Pre-compression by the piston over 0-6 deg, then a 30 deg relief groove (0-4 mm^2) before the
# kidney opens over 24 deg; the same, mirrored, for decompression after the top dead centre.
valve_plate:
  delivery: [[6, 0], [36, 4], [60, 150], [150, 150], [180, 0]]
  suction: [[186, 0], [216, 4], [240, 150], [330, 150], [360, 0]]
  smoothing_width: 5.0         # deg: the smoothed pump's areas, convolved with a Gaussian
suction_pressure: 2.0e5        # Pa (boost), absolute
case_pressure: 1.0e5           # Pa, absolute
tank_pressure: 1.0e5           # Pa, downstream of the outlet orifice
leakage:                       # eq. 87, laminar gap flows per chamber to the case
  valve_plate:   {gap: 20.0e-6, width: 0.030, length: 0.004}    # Q_SK: sealing lands, flat gap
  cylinder_block: {gap: 15.0e-6, width: 0.020, length: 0.006}    # Q_SB: block / valve plate face
  piston_slipper:                                              # Q_SG
    piston: {gap: 15.0e-6, length: 0.030}                       # annular gap, bore diameter
    slipper: {gap: 20.0e-6, inner_radius: 0.003, outer_radius: 0.012}
line:                          # delivery: gallery, hose in lumped segments, valve block
  gallery_volume: 5.0e-5       # m^3, pump outlet passage (fluid bulk modulus)
  hose:
    length: 1.0
    diameter: 0.019
    segments: 4
    bulk_modulus: 0.5e+9       # Pa, effective: fluid and hose wall compliance
    wall_damping: 9.0e-5       # s, Kelvin-Voigt wall: loss factor 2 pi f tau (0.2 at 350 Hz)
  block_volume: 1.0e-4         # m^3, valve block at the hose end (fluid bulk modulus)
outlet:                        # servo valve: an orifice whose area follows the speed
  reference_speed_rpm: 2000.0

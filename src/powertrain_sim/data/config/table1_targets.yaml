# Modal targets for `powertrain-sim identify`: Li & Singh (2015), Table 1.
# Linearised 4DOF model: backlash closed (b = 0), one clutch stage active, flywheel fixed.
# Eigenvector magnitudes: flywheel, clutch hub, input shaft + headset gear, countershaft,
# output gear; rotations, largest entry scaled to 1.
# For your own vehicle: replace the numbers with your measured/computed modes; drop
# `shapes` where you have none, and list in `free` what you want fitted.
stages:
  I:
    frequencies_hz: [12, 446, 2172, 2515]
    shapes:
      - [0.00, 1.00, 1.00, 1.00, 1.00]
      - [0.00, 1.00, 0.19, 0.22, 0.23]
      - [0.00, 0.01, 0.19, 0.01, 1.00]
      - [0.00, 0.02, 0.80, 0.33, 1.00]
  II_d:
    frequencies_hz: [52, 460, 2172, 2515]
    shapes:
      - [0.00, 0.93, 1.00, 0.93, 0.93]
      - [0.00, 1.00, 0.18, 0.20, 0.20]
      - [0.00, 0.01, 0.20, 0.01, 1.00]
      - [0.00, 0.02, 0.86, 0.37, 1.00]
free: [I1, I2, I3, I4, K12, Kg, r_hi, r_ho, r_ui, r_uo, K_I, K_II_d]
# bounds: {I1: [1.0e-3, 3.0e-2]}   # overrides of the built-in plausibility box (SI)

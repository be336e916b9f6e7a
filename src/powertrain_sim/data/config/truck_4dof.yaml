# Vehicle parameter set of the 4DOF driveline model (Li & Singh 2015, Eqs. 1-7).
# Medium-duty pickup, 4-cylinder gasoline engine, 6-speed manual gearbox in neutral.
# SI units throughout (REP-103). The paper publishes no parameter values, so:
#   [T1]  identified by `powertrain-sim identify --targets config/table1_targets.yaml`
#         so that the linearised model reproduces Table 1 (frequencies within 0.05 %,
#         eigenvector magnitudes within 0.05); started from the [E] values below and held
#         near them by a weak prior, inside a plausibility box (study/identify.py).
#   [E]   engineering estimate for this class of vehicle (typical catalogue ranges of
#         clutch dampers and manual-gearbox parts), chosen so that the start-up response
#         has the paper's nature (12 Hz clutch mode excited near 0.45 s, stage I/II
#         impacts on both sides, single- and double-sided gear rattle).
#   [P]   stated in the paper.
# Note: Table 1's eigenvectors have countershaft and output gear turning about as far as
# the input shaft in the clutch mode, so both gear ratios come out close to 1.

# Inertias, kg m^2
I1: 0.00286385      # [T1] clutch hub and disc
I2: 0.00330897      # [T1] input shaft and headset gear
I3: 0.0099328       # [T1] countershaft and its "welded" gears
I4: 0.000563604     # [T1] unloaded output gear
# Shaft and meshes
K12: 18761.7        # [T1] N m/rad, input shaft (hub to headset gear)
Kg: 239397000.0     # [T1] N/m, mesh stiffness on the line of action, K23 = K34
r_hi: 0.0488121     # [T1] m, base radius, headset gear on the input shaft
r_ho: 0.0503567     # [T1] m, base radius, headset gear on the countershaft
r_ui: 0.0207965     # [T1] m, base radius, countershaft gear of the unloaded pair
r_uo: 0.0210206     # [T1] m, base radius, unloaded output gear
b: 1.0e-4           # [P]  m, backlash of both pairs (0.1 mm)
# Viscous damping
C01: 0.05           # [E]  N m s/rad, clutch damper (about 2 % of critical in the clutch mode)
C12: 0.45           # [E]  N m s/rad, input shaft (about 2 % at 446 Hz)
C23: 1200.0         # [E]  N s/m, headset mesh (about 5 % of critical)
C34: 800.0          # [E]  N s/m, unloaded mesh
# Multi-staged clutch damper, Eq. (1)
K_I: 91.3995        # [T1] N m/rad, pre-damper (1.6 N m/deg), from the 12 Hz clutch mode
K_II_c: 900.0       # [E]  N m/rad, coast main springs (about half the drive side)
K_II_d: 1826.5      # [T1] N m/rad, drive main springs (32 N m/deg), from the 52 Hz mode
K_III: 3.6e+4       # [E]  N m/rad, stopper (20 x K_II_d)
phi_I_c: 0.035      # [E]  rad, pre-damper travel, coast (2.0 deg)
phi_I_d: 0.060      # [E]  rad, pre-damper travel, drive (3.4 deg)
phi_II_c: 0.070     # [E]  rad, main-spring travel, coast (4.0 deg)
phi_II_d: 0.140     # [E]  rad, main-spring travel, drive (8.0 deg)
Tp: 5.0             # [E]  N m, preload of the main springs (jump at the I/II boundary)
H_I: 0.3            # [E]  N m, hysteresis loop height, pre-damper
H_II_c: 4.0         # [E]  N m, hysteresis, coast main stage
H_II_d: 8.0         # [E]  N m, hysteresis, drive main stage
# Drag torques (oil churning, bearings), constants resisting rotation
T_D1: 0.1           # [E]  N m, on the output gear
T_D2: 0.8           # [E]  N m, on the countershaft
T_D3: 0.5           # [E]  N m, on the input shaft
# Gear mesh damping: "always" (the paper's Eqs. 3-5, also across the open backlash) or
# "contact" (only while a flank is in contact, as Modelica's ElastoBacklash); docs/model.md
mesh_damping: always
# No smoothing: the damper stages, preload, stick-slip friction and backlash are integrated
# exactly, with event-located switching (docs/model.md). The former keys eps_theta01 and
# eps_dtheta01 are deprecated (they still load, with a warning).
# Uncertainty of the estimated values, for `powertrain-sim uncertainty` (docs/analysis.md):
# relative one-sigma of each [E] parameter above (log-normal draws about the value here);
# the [T1] values are held (fitted to Table 1), the [P] one is the paper's. `input`: the
# synthetic inputs' ripple amplitude (orders 2, 4, 6 together) and cranking speed.
uncertainty:
  parameters:
    C01: 0.5
    C12: 0.5
    C23: 0.5
    C34: 0.5
    K_II_c: 0.2
    K_III: 0.3
    phi_I_c: 0.15
    phi_I_d: 0.15
    phi_II_c: 0.15
    phi_II_d: 0.15
    Tp: 0.3
    H_I: 0.3
    H_II_c: 0.3
    H_II_d: 0.3
    T_D1: 0.3
    T_D2: 0.3
    T_D3: 0.3
  input:
    ripple: 0.25
    crank_speed: 0.1

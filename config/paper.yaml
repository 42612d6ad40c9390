# EMVA plant parameters: the seed paper's Tables 1-2 verbatim (in SI), and every value the
# paper leaves out with how it was chosen. All units SI. Checked on load
# (emva_ros/core/params.py): a missing, unknown, mistyped or out-of-range key is refused.

mechanics:
  m_a: 0.25          # kg, Table 1 armature mass
  m_v: 0.16          # kg, Table 1 valve mass
  k_u: 75000.0       # N/m, Table 2 upper spring (75 kN/m)
  k_l: 75000.0       # N/m, Table 2 lower spring (75 kN/m)
  k_m: 250000.0      # N/m, Table 2 valve stem stiffness (250 kN/m)
  c_m: 60.0          # N s/m, Table 2 armature damping (on x_a - x_v as in eqs 21-23)
  c_l: 60.0          # N s/m, Table 2 valve-guide damping
  lift: 0.006        # m, Table 2 maximum valve lift (6 mm)
  # Not in the paper. Hydraulic-lash-adjuster-free EMVAs run 0.05-0.2 mm of lash so the
  # valve seats before the armature lands; 0.1 mm.
  lash: 0.0001       # m
  # Not in the paper (delta_o1 = F0/k_l, delta_o2 = F0/k_u of eqs 15-16). Both springs must
  # stay compressed over the whole stroke: F0 > k_u * stroke / 2 = 327 N (checked on load);
  # 400 N leaves ~20 % margin and seats the valve with ~200 N when closed.
  preload_force: 400.0  # N

contact:
  # Not in the paper. Hunt-Crossley F = k p (1 + alpha dp/dt). k = 2e7 N/m keeps the contact
  # period (pi sqrt(m_a/k) = 350 us) resolvable by the 25 us RK4 substep and the holding
  # penetration below 20 um; alpha = 1.5 s/m gives a restitution of about 0.5 at 0.5 m/s.
  stiffness: 2.0e7   # N/m
  damping_alpha: 1.5 # s/m

coil:
  resistance: 0.35     # ohm, Table 1
  supply_voltage: 24.0 # V, Table 1 (the driver clips commands to +-24 V)
  bidirectional: false # half bridge: the current cannot reverse (no permanent magnet)

magnet:
  model: saturating    # inverse_square (eq 4) or saturating (eqs 8, 11)
  # Not in the paper; calibrated (see docs/reproduction.md). With Table 2's damping the
  # catching magnet must add about 0.6 J in the last 2 mm, so K_ka is set so 40 A pulls
  # about 500 N at 1.5 mm; the unsaturated force per flux, F = lambda^2/(4 K_ka), then
  # needs about 0.05 Wb to hold 800 N: a 2 ms release at -24 V. R = 0.35 ohm on 24 V
  # allows 68 A. Inductance 2 K_ka/K_kb = 15 mH seated, 0.33 mH at full gap.
  k_ka: 1.5e-6         # N m^2/A^2, eq (4)
  k_kb: 2.0e-4         # m, eq (4): residual (iron-path) gap
  leakage_inductance: 2.0e-5  # H, eq (7): = lambda_s c3, so both models match at low current
  # Saturating model, eq (8). Low-current equivalence with eq (4): lambda_s c1 = K_ka,
  # c2 = K_kb. lambda_s = 0.08 Wb puts the knee near the holding flux (about 0.05 Wb).
  lambda_s: 0.08       # Wb
  c1: 1.875e-5         # m/A   (= K_ka / lambda_s)
  c2: 2.0e-4           # m     (= K_kb)
  c3: 2.5e-4           # 1/A   (= leakage_inductance / lambda_s)
  # eq (2) B-H curve of the core steel: initial permeability B_s h_s = 3.5e-3 H/m
  # (mu_r about 2800), 1.86 T at 10 kA/m: a soft magnetic steel.
  b_s: 0.35            # T
  h_s: 0.01            # m/A
  pole_area: 1.0e-3    # m^2, for the air-gap energy of eq (9) (about 36 mm square)
  pm_bias_current: 0.0 # A, hybrid-MMF permanent magnet as coil amperes (0: none)

loads:
  # eq (17) with Table 1's guide; engine oil at 100 C has gamma about 0.01 Pa s. With the
  # printed 0.5 mm clearance this gives only 0.009 N s/m, beside c_l = 60 N s/m.
  oil_viscosity: 0.01      # Pa s
  guide_diameter: 0.006    # m, Table 1
  guide_length: 0.024      # m, Table 1
  guide_clearance: 0.0005  # m, Table 1
  # eq (18). Not in the paper: a 30 mm intake valve face for a 6 mm stem; the port at 1 bar.
  valve_face_diameter: 0.030  # m
  port_pressure: 1.0e5        # Pa
  # Not in the paper: eq (18)'s pressure difference acts fully on the seated valve and
  # collapses as the flow area opens; weight exp(-lift / scale). 0.5 mm: at lift d/4 the
  # curtain area equals the face area, a twelfth of that gives most of the pressure drop.
  gas_lift_scale: 0.0005      # m
  disturbance_force: 0.0      # N, downward (opening) positive

solver:
  substeps: 4        # RK4 steps per control period (25 us at the 100 us default)

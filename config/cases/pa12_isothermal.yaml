# The MercuryDPM isothermal neck-growth scene (docs/model.md section 2): a free PA12 pair,
# R = 32.1 um, SinterLin with VISCOELASTIC_CONTACT, explicit delta_p update, dt = t_c/1000, no heat.
# Reproduces the reference runs in tests/data/mercurydpm_neckgrowth/ row for row (parity test).
name: pa12_isothermal
description: Isothermal neck growth of a virgin PA12 pair (MercuryDPM reference scene), R = 32.1 um
material: pa12
scene:
  radius_m: 32.1e-6                 # m, driver setting
  density_kg_m3: 1000.0             # kg/m^3, driver setting (not PA12's 1020)
  chamber_temperature_C: 155.0      # degC; unused (isothermal)
  end_time_s: 20.0                  # s
  heat: false
  initial_state: rest              # delta_p(0) = 0, as the MercuryDPM driver
  initial_neck_note: centres at -/+(1 - 1e-5) R, i.e. delta_0 = 2e-5 R, a/R(0) = sqrt(2e-5)
contact:
  law: mercurydpm                   # operation-for-operation MercuryDPM (explicit delta_p update)
  sinter_type: viscoelastic
  softening: false
integration:
  fidelity: dynamic                 # parity law: MercuryDPM step by step (auto would choose dynamic too)
  steps_per_collision: 1000         # dt = t_c / 1000 = 1.8094585370294287e-6 s
  max_time_step_s: 1.0
  output:
    mode: mercurydpm_rows           # every floor(t_end/dt/120) = 92108 steps, and the last step
    rows: 120
fixed:
  stiffness: 3.21e-4                # N/m, k1 = 10 R
  k2max_ratio: 10.0                 # k2max = 10 k1
  kc_ratio: 1.0                     # kc = k1
  plasticity_depth: 1.45            # phi_f
  restitution: 0.1                  # e
  sinter_adhesion_ratio: 0.0016     # f_s = 0.0016 k1 [N/m]
  compliance: 3.0303030303030305e-10  # 1/Pa, C0 = 1/(2E), E = 1.65 GPa
  surface_tension: 0.041            # N/m
  initial_neck_ratio: 0.004472135954999579  # sqrt(2e-5)
parameters:
  - name: fluidity                  # C1
    unit: 1/(Pa s)
    lower: 1.0e-3
    upper: 100.0
    scale: log
    default: 0.1
  - name: separation_distance       # delta_c
    unit: m
    lower: 1.0e-9
    upper: 1.0e-3
    scale: log
    default: 1.0e-7
experiments:
  - name: pa12_isothermal
    neck_ratio: ../../data/experimental/pa12_isothermal_r32um_neck.csv
    noise:                          # digitised on a 0.165 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.2, 0.5, 1.0, 2.0, 5.0]}

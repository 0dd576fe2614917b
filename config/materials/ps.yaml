# Polystyrene (PS) as used by Hejmady et al. (Soft Matter 15 (2019) 1373-1387) and the seed paper
# (Alvarez et al. 2024). SI units throughout; temperatures in degC (converted to K on load).
# Sources: [T1] seed paper Table 1, [T2] Table 2, [M5] docs/model.md section 5,
#          [RT] docs/optics.md "The physics" (beam geometry of the original tracer).
name: ps
description: Polystyrene particles (Hejmady et al. 2019)
radius_m: 60.0e-6                     # m, particle radius R0 [T1]
density_kg_m3: 1040.0                 # kg/m^3 [T1]
thermal_conductivity_W_mK: 0.167      # W/(m K) [T1]
thermal_expansion_1_K: 1.7e-5         # 1/K, linear expansion coefficient (printed 1/degC) [T1]
heat_capacity_J_kgK: 1320.0           # J/(kg K) [T1]
surface_tension_N_m: 0.0356           # N/m (35.6 mN/m) [T1]
youngs_modulus_Pa: 1.226e9            # Pa (1226 MPa) [T1]
poisson_ratio: 0.35                   # - [T1]
melting_temperature_C: 100.0          # degC, the paper's "T_melt ~ 100 degC" [M5]: amorphous PS does not melt, this is its T_g
glass_transition_temperature_C: 100.0 # degC, bulk T_g of atactic PS [TG]; the seed paper prints 62 degC [M5] (read by no equation here)
softening_range_K: 10.0               # K, T_var of Eq. 8 (paper section 4.2: 10 degC)
optics:
  refractive_index: 1.5997            # - [T2]
  attenuation_coefficient_1_m: 27400.0  # 1/m, Beer-Lambert mu [T2]
laser:                                # the experimental set-up used with this material [T1]
  spot_radius_m: 20.0e-6              # m, Gaussian beam radius R_L [T1]
  beam_angle_from_normal_deg: 30.0    # deg from the downward bed normal, in the y-z plane [RT]
viscosity:                            # zero-shear viscosity eta(T) of the kinetic contact law
  law: wlf                            # amorphous PS above its glass transition
  viscosity_Pa_s: 1.0e12              # Pa s, eta_g at T_g [EG]
  reference_temperature_C: 100.0      # degC, T_g of PS [TG] (the 'T_melt = 100 degC' above is this T_g)
  wlf_c1: 17.44                       # -, universal WLF constant [WLF]
  wlf_c2_K: 51.6                      # K, universal WLF constant [WLF]
  sources: >-
    [WLF] M.L. Williams, R.F. Landel, J.D. Ferry, J. Am. Chem. Soc. 77 (1955) 3701-3707 (universal
    constants referenced to T_g). [TG] T_g of atactic PS ~ 100 degC (J.D. Ferry, Viscoelastic Properties
    of Polymers, 3rd ed., Wiley 1980), used for T_g above too; the seed paper's 'T_g ~ 62 degC' is not used.
    [EG] eta(T_g) ~ 1e12 Pa s, the conventional viscosity at the glass transition (C.A. Angell,
    Science 267 (1995) 1924-1935).

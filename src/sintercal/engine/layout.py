"""Column layout of the per-sample parameter matrix passed to the numba kernels.

The kernels take one float64 matrix ``P[N, N_PARAMS]`` (one row per sample) so that a batch of
parameter sets is a single contiguous array; these integer constants name its columns. All values are
SI (m, kg, s, N, Pa, J, W, K).

One layout serves every contact law (:mod:`.laws`): the columns below are filled for every law by
:meth:`sintercal.engine.scene.PairScene.matrix`; a law with parameters of its own (the kinetic law's
viscosity, neck angle, ...) declares a block of ``ContactLaw.columns`` columns starting at
``N_PARAMS`` in its module, and its packer fills only that block.
"""

# geometry and inertia
RADIUS = 0            # reference radius R0 at T_REF [m]
MASS = 1              # particle mass, conserved (equal spheres) [kg]
OVERLAP0 = 2          # initial overlap delta_0 [m]
# contact law
K1 = 3                # loading stiffness k1 at low temperature [N/m]
K2MAX = 4             # maximum unloading stiffness [N/m]
KC = 5                # cohesive stiffness [N/m]
PHI_F = 6             # plasticity depth phi_f [-]
DAMPING = 7           # viscous damping gamma_n [kg/s]
SINTER_ADHESION = 8   # f_s [N/m]; constant pull f_s * D while in contact
COMPLIANCE = 9        # instantaneous compliance C0 [1/Pa]
SURFACE_TENSION = 10  # gamma [N/m]
FLUIDITY = 11         # C1 [1/(Pa s)]
SEPARATION = 12       # delta_c [m]
SINTER_TYPE = 13      # 0 none, 2 VISCOELASTIC_CONTACT (mercurydpm law)
# heat
HEAT_CAPACITY = 14    # c_p [J/(kg K)]
CONDUCTIVITY = 15     # k_cond [W/(m K)]
CONVECTION = 16       # h [W/(m^2 K)]
EMISSIVITY = 17       # epsilon [-]
T_FLUID = 18          # surrounding fluid temperature for convection [K]
T_ENV = 19            # radiative environment temperature [K]
T_INITIAL = 20        # initial particle temperature [K]
EXPANSION = 21        # linear thermal expansion alpha [1/K]
T_REF = 22            # reference temperature of RADIUS [K]
T_MELT = 23           # melting temperature in k1(T) [K]
T_VAR = 24            # softening range T_var in k1(T) [K]; <= 0 disables softening
LASER_ENERGY = 25     # E_in [J]
PULSE_DURATION = 26   # t_L [s]
PULSE_START = 27      # pulse-start offset from t = 0 [s]
LASER_GAIN = 28       # effective absorption gain [-] (explicit, calibratable; docs/model.md section 4.4)
HEAT = 29             # 1.0: integrate temperatures and expansion; 0.0: isothermal
PLASTIC0 = 30         # initial plastic overlap delta_p(0) [m]
N_PARAMS = 31

# codes of the spring laws in the dynamic and quasi-static kernels (their ``law`` argument)
LAW_MERCURYDPM = 0        # SinterLin, explicit delta_p update: operation-for-operation parity
LAW_MERCURYDPM_STABLE = 1 # same law, delta_p relaxed exactly over a step (stiffness-proof)
LAW_PAPER = 2             # Eq. 7-24 made consistent (docs/model.md section 3)
LAWS = {"mercurydpm": LAW_MERCURYDPM, "mercurydpm_stable": LAW_MERCURYDPM_STABLE, "paper": LAW_PAPER}

# sinter types (mercurydpm law; MercuryDPM's code 1, FRENKEL, has no case here)
SINTER_NONE = 0
SINTER_VISCOELASTIC = 2

# regimes reported per output row
REGIME_NONE = 0        # not in contact
REGIME_ADHESIVE = 1    # below the JKR radius: no growth
REGIME_VISCOELASTIC = 2
REGIME_VISCOUS = 3     # Frenkel-Pokluda
REGIME_CAP = 4         # plastic overlap at its cap delta*
#: the names tables and figures use for the REGIME_* codes
REGIME_NAMES = {REGIME_NONE: "no contact", REGIME_ADHESIVE: "adhesive", REGIME_VISCOELASTIC: "visco-elastic",
                REGIME_VISCOUS: "viscous", REGIME_CAP: "cap"}

# per-sample status of the kernels
STATUS_OK = 0
STATUS_NONFINITE = 1       # the state became NaN/inf
STATUS_TOO_MANY_STEPS = 2  # quasi-static: adaptive step budget exhausted
STATUS_STEP_UNDERFLOW = 3  # quasi-static: step size underflow
STATUS_CROSSED = 4         # the centres met or crossed (overlap >= 2R): no pair any more
STATUS_NAMES = {STATUS_OK: "ok", STATUS_NONFINITE: "non-finite state", STATUS_TOO_MANY_STEPS: "too many adaptive steps",
                STATUS_STEP_UNDERFLOW: "step-size underflow", STATUS_CROSSED: "centres crossed"}

# energy ledger columns [J]
LEDGER_ABSORBED = 0
LEDGER_STORED = 1
LEDGER_CONVECTED = 2
LEDGER_RADIATED = 3
N_LEDGER = 4

# columns of the output rows rows[N, K, N_ROW] that both kernels fill (one row per output time)
ROW_NECK = 0           # a/R = sqrt(delta / Rbar) [-] with the current mean radius
ROW_T1 = 1             # temperature of particle 1 [K]
ROW_T2 = 2             # temperature of particle 2 [K]
ROW_OVERLAP = 3        # overlap delta [m]
ROW_PLASTIC = 4        # plastic overlap delta_p [m]
ROW_REGIME = 5         # REGIME_* code
ROW_LEDGER = 6         # first of the N_LEDGER energy-ledger columns [J]
N_ROW = ROW_LEDGER + N_LEDGER

# the dynamic kernel's state after its last step, final[N, N_FINAL]: the hand-over to the quasi-static
# kernel, and every variable the dynamic kernel carries from step to step, so that a run resumes
# from it bit for bit
FINAL_HALF_DISTANCE = 0  # x, half the centre distance [m]
FINAL_VELOCITY = 1       # dx/dt [m/s]
FINAL_PLASTIC = 2        # delta_p [m]
FINAL_T1 = 3             # [K]
FINAL_T2 = 4             # [K]
FINAL_ABSORBED = 5       # ledger [J]
FINAL_CONVECTED = 6
FINAL_RADIATED = 7
FINAL_STORED = 8         # ledger [J]
FINAL_FORCE = 9          # the last step's force on particle 2 [N] (its closing half kick)
FINAL_THETA = 10         # paper law: the last Newton solution
FINAL_W_FP = 11          # mercurydpm laws: the last Frenkel-Pokluda cube root
FINAL_REGIME = 12        # REGIME_* code
N_FINAL = 13

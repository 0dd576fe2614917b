"""The registry of model parameters a case can fix or calibrate (pure data, SI units).

Every name here can appear under a case's ``fixed:`` mapping (a value) or in its ``parameters:`` list
(calibratable, with bounds). ``default`` is used when a case does neither.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelParameter:
    name: str
    unit: str
    symbol: str
    description: str
    default: float | None  # None: taken from the material or the scene (engine.scene.build_scene)
    positive: bool = True


_P = ModelParameter
MODEL_PARAMETERS = {p.name: p for p in (
    _P("stiffness", "N/m", "k1", "loading stiffness k1 (low-temperature value of Eq. 8)", 1.0e-3),
    _P("fluidity", "1/(Pa s)", "C1", "fluidity C1 of the creep compliance (Eq. 14)", 1.0e-2),
    _P("surface_tension", "N/m", "gamma", "surface tension gamma", None),
    _P("separation_distance", "m", "delta_c", "range of the adhesive force delta_c (Eq. 12); "
       "default: a quarter of the radius (Table 4)", None),
    _P("convection", "W/(m^2 K)", "h", "convective heat-transfer coefficient (Table 5's k_conv)", 500.0),
    _P("emissivity", "-", "epsilon", "emissivity", 0.5),
    _P("laser_gain", "-", "G", "effective absorption gain: absorbed power = G (E_in/t_L) e_i "
       "(explicit stand-in for the heated-zone effect, docs/model.md section 4.4)", 1.0),
    _P("pulse_start", "s", "t_0", "pulse-start offset of the laser from t = 0 of the data (docs/model.md section 5)",
       0.0, positive=False),
    _P("initial_neck_ratio", "-", "x_0", "neck ratio a/R at t = 0; sets the initial overlap delta_0 = R x_0^2",
       0.1414),
    _P("k2max_ratio", "-", "k2/k1", "maximum unloading stiffness over k1 (Table 4: 5)", 5.0),
    _P("kc_ratio", "-", "kc/k1", "cohesive stiffness over k1 (Table 4: 2)", 2.0),
    _P("plasticity_depth", "-", "phi_f", "plasticity depth phi_f (text: cbrt(2); Table 4: cbrt(4))", 2.0 ** (1 / 3)),
    _P("restitution", "-", "e", "coefficient of restitution, in (0, 1] (Table 4: 0.15)", 0.15),
    _P("sinter_adhesion_ratio", "-", "f_s/k1", "sinter adhesion f_s over k1; the pull is f_s * D "
       "(PS driver: 1e-3; replaces the printed delta_a = 1 mm, docs/model.md section 8)", 1.0e-3),
    _P("compliance", "1/Pa", "C0", "instantaneous compliance C0; default (1 - nu^2)/E of the material", None),
    # kinetic law (docs/engine.md, "Kinetic pair model"); defaults from the material's viscosity block
    _P("viscosity", "Pa s", "eta_ref", "zero-shear viscosity at the viscosity law's reference temperature "
       "(Arrhenius: T_ref; WLF: T_g); kinetic law; default: the material's viscosity block", 1.0e3),
    _P("viscosity_reference_temperature", "K", "T_ref", "reference temperature of the viscosity law "
       "(Arrhenius: T_ref; WLF: the glass transition T_g); kinetic law", 453.15),
    _P("activation_energy", "J/mol", "E_a", "activation energy of the Arrhenius viscosity; kinetic law", 5.0e4),
    _P("wlf_c1", "-", "C1_WLF", "WLF constant C1 (decades); kinetic law", 17.44),
    _P("wlf_c2", "K", "C2_WLF", "WLF constant C2; kinetic law", 51.6),
    _P("neck_lag_length", "m", "l", "length l of the neck-temperature lag, tau = l^2/alpha (0: the neck "
       "is at the particle temperature); kinetic law", 0.0),
    _P("neck_heating", "K/W", "H", "excess of the laser-heated neck zone over its particle per watt of "
       "the beam it absorbs, (E_in/t_L) e_i (0: no heated zone); the neck temperature lags "
       "T_i + H (E_in/t_L) e_i; kinetic law", 0.0),
)}


def parameter_names() -> list[str]:
    return sorted(MODEL_PARAMETERS)

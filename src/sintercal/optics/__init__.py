"""sintercal.optics: laser absorption by a particle doublet (ray tracer, sweep and fit).

The argument of every curve, fit and table here is ``r = δ/(2R)`` (δ = 2R − L).
"""

from .fit import ARGUMENT, AbsorptionFit, absorption_fit_for_material, fit_absorption_curve
from .geometry import DoubletGeometry, doublet_geometry, enlarged_diameter_ratio
from .sweep import AbsorptionSweep, default_overlap_grid, sweep_absorption
from .table6 import table6_comparison
from .tracer import DoubletOptics, TraceResult, trace_doublet

__all__ = ["ARGUMENT", "AbsorptionFit", "AbsorptionSweep", "DoubletGeometry", "DoubletOptics", "TraceResult",
           "absorption_fit_for_material", "default_overlap_grid", "doublet_geometry", "enlarged_diameter_ratio",
           "fit_absorption_curve", "sweep_absorption", "table6_comparison", "trace_doublet"]

"""Validated configuration: materials as plain data and cases as typed, immutable objects
(:class:`Case`), checked against JSON schemas."""

from .case_types import Case, Experiment, Parameter, Population
from .case import (experiment_laser_energy_J, experiment_radius_m, has_laser, load_case,
                   restrict_case, uses_traced_absorption)
from .loader import (
    MATERIALS_DIR,
    load_material,
    material_path,
    load_yaml,
    validate,
)

__all__ = ["Case", "Experiment", "MATERIALS_DIR", "Parameter", "Population", "experiment_laser_energy_J", "experiment_radius_m", "has_laser",
           "load_case", "load_material", "material_path", "load_yaml", "restrict_case",
           "uses_traced_absorption", "validate"]

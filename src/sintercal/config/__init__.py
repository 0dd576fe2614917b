"""Validated configuration: materials and cases as plain data, checked against JSON schemas."""

from .case import (experiment_laser_energy_J, experiment_radius_m, has_laser, load_case,
                   restrict_case, uses_traced_absorption)
from .loader import (
    MATERIALS_DIR,
    load_material,
    material_path,
    load_yaml,
    validate,
)

__all__ = ["MATERIALS_DIR", "experiment_laser_energy_J", "experiment_radius_m", "has_laser",
           "load_case", "load_material", "material_path", "load_yaml", "restrict_case",
           "uses_traced_absorption", "validate"]

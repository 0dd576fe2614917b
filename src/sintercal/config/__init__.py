"""Validated configuration: materials and cases as plain data, checked against JSON schemas."""

from .case import has_laser, load_case, uses_traced_absorption
from .loader import (
    MATERIALS_DIR,
    load_material,
    material_path,
    load_yaml,
    validate,
)

__all__ = ["MATERIALS_DIR", "has_laser", "load_case", "load_material", "material_path", "load_yaml",
           "uses_traced_absorption", "validate"]

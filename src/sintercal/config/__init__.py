"""Validated configuration: materials and cases as plain data, checked against JSON schemas."""

from .loader import (
    CONFIG_DIR,
    load_case,
    load_material,
    load_yaml,
    validate,
)

__all__ = ["CONFIG_DIR", "load_case", "load_material", "load_yaml", "validate"]

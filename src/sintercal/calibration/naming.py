"""One naming and units convention for the output files (CSV, HDF5, NetCDF).

A series is named ``"<experiment>.<observable>"`` by what it observes, without a unit
(``ps_e19.temperature``, not ``ps_e19.temperature_K``); its unit is an attribute or a column. Units
are plain CF-style strings (UDUNITS syntax): ``"K"``, ``"s"``, ``"N/m"``, ``"1/(Pa s)"``, and ``"1"``
for a dimensionless quantity (the case files' ``"-"``).
"""

from __future__ import annotations

#: unit suffixes of the likelihood's observable names (``temperature_K``) -> the CF unit they mean
UNIT_SUFFIXES = {"_K": "K", "_s": "s", "_m": "m"}


def cf_unit(unit) -> str:
    """A unit as a CF-style string: ``"-"``, ``""`` or None (dimensionless) -> ``"1"``."""
    unit = "" if unit is None else str(unit).strip()
    return "1" if unit in ("", "-") else unit


def squared_unit(unit) -> str:
    """CF unit of a squared quantity (a variance): ``"N/m" -> "(N/m)^2"``, ``"-" -> "1"``."""
    unit = cf_unit(unit)
    return "1" if unit == "1" else f"({unit})^2"


def split_observable(observable: str) -> tuple[str, str]:
    """``(name, unit)`` of an observable: ``"temperature_K" -> ("temperature", "K")``,
    ``"neck_ratio" -> ("neck_ratio", "1")``."""
    for suffix, unit in UNIT_SUFFIXES.items():
        if observable.endswith(suffix) and len(observable) > len(suffix):
            return observable[:-len(suffix)], unit
    return observable, "1"


def series_name(name: str) -> str:
    """Output name of a series: ``"ps_e19.temperature_K" -> "ps_e19.temperature"`` (idempotent;
    a name without an experiment part loses its unit suffix alone)."""
    experiment, dot, observable = name.rpartition(".")
    return f"{experiment}{dot}{split_observable(observable)[0]}"


def series_unit(name: str) -> str:
    """CF unit of a series' SI values (HDF5, NetCDF) from its likelihood name's observable suffix:
    ``"ps_e19.temperature_K" -> "K"`` (the output name has lost it: pass the likelihood's)."""
    return split_observable(name.rpartition(".")[2])[1]

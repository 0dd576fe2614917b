"""Read measured time series (CSV) with checks that name the file, column and offending value."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ConfigError

#: the series a case's experiments read from data files (their keys ``experiments[].<observable>``)
#: -> the CSV value column; which of them a case may use is its scene's choice (:mod:`sintercal.scenes`)
COLUMNS = {"neck_ratio": "neck_ratio", "temperature": "temperature_C"}


#: Most rows of a measured series: the digitised curves have tens to hundreds of points, and every
#: row becomes a column of each simulation's output grid (a 1e6-row file asks for tens of GiB).
MAX_DATA_ROWS = 10_000
#: Largest data file read [bytes], checked before parsing (well above MAX_DATA_ROWS rows).
MAX_DATA_BYTES = 4 << 20
#: What a column name may look like to be quoted in a message: a file that is no data file (a
#: mistyped path) has its first line taken as the header, which is not echoed.
_COLUMN_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_ .()\[\]-]{0,63}$")


def read_series(path: str | Path, observable: str, column: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read ``time_s`` and the observable's column from a CSV file.

    ``column`` names the value column (``experiments[].series``); by default the observable's
    column of :data:`COLUMNS`.

    The file must be named ``*.csv``, be at most :data:`MAX_DATA_BYTES` large and hold at most
    :data:`MAX_DATA_ROWS` rows; messages quote column names only, never other content of the file.

    Returns
    -------
    times : ndarray
        Strictly increasing times [s].
    values : ndarray
        Neck ratio a/R [-], temperature [degC] or the observable's values, as in the file.
    """
    path = Path(path)
    column = column or COLUMNS[observable]
    if path.suffix.lower() != ".csv":
        raise ConfigError("a data file must be a CSV file named *.csv", file=str(path))
    if not path.is_file():
        raise ConfigError("data file not found", file=str(path))
    size = path.stat().st_size
    if size > MAX_DATA_BYTES:
        raise ConfigError(f"data file is {size} bytes, more than {MAX_DATA_BYTES}; a measured series "
                          f"has at most {MAX_DATA_ROWS} rows", file=str(path))
    try:
        frame = pd.read_csv(path, comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not a readable CSV file: {exc}", file=str(path)) from None
    for col in ("time_s", column):
        if col not in frame.columns:
            named = [str(c) for c in frame.columns]
            found = (f"columns are {named}" if named and all(_COLUMN_NAME.match(c) for c in named)
                     else "its first line is not a header of column names")
            raise ConfigError(f"missing column {col!r}; {found}", file=str(path), key=col)
    if len(frame) > MAX_DATA_ROWS:
        raise ConfigError(f"{len(frame)} rows, more than {MAX_DATA_ROWS}; thin the series (every row "
                          "becomes a point of each simulation's output grid)", file=str(path), key=column,
                          value=len(frame))
    for col in ("time_s", column):  # the first entry that is no number, by its data row
        numbers = pd.to_numeric(frame[col], errors="coerce")
        bad = np.flatnonzero(numbers.isna().to_numpy() & frame[col].notna().to_numpy())
        if bad.size:
            raise ConfigError(f"non-numeric entry in data row {bad[0] + 1}", file=str(path), key=col,
                              value=str(frame[col].iloc[bad[0]]))
    times = frame["time_s"].to_numpy(dtype=float)
    values = frame[column].to_numpy(dtype=float)
    if len(times) < 2:
        raise ConfigError(f"needs at least 2 rows, has {len(times)}", file=str(path))
    for name, arr in (("time_s", times), (column, values)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ConfigError(f"non-finite value in row {bad[0] + 1}", file=str(path), key=name, value=arr[bad[0]])
    steps = np.diff(times)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise ConfigError(f"times must increase strictly; row {i + 2} has {times[i + 1]} after {times[i]}",
                          file=str(path), key="time_s", value=float(times[i + 1]))
    if times[0] < 0:
        raise ConfigError("times must be >= 0 (seconds from the pulse start)", file=str(path), key="time_s",
                          value=float(times[0]))
    return times, values


#: Largest full-coalescence neck ratio of two equal spheres is 2**(1/3) = 1.26; digitised real pairs
#: pass it by a few per cent (1.305 in a PA12 isothermal replicate); above 1.4 the
#: values are not a/R (a diameter ratio, or percent).
NECK_RATIO_MAX = 1.4
#: How far [K] the first measured temperature may lie from the chamber temperature: the model starts
#: the pair at the chamber temperature, so the series must too.
START_TEMPERATURE_TOLERANCE_K = 30.0
KELVIN = 273.15


def check_plausible(path: str | Path, observable: str, times: np.ndarray, values: np.ndarray,
                    chamber_temperature_C: float, column: str | None = None) -> None:
    """Refuse series that cannot belong to the case's scene (wrong unit, wrong quantity).

    * ``neck_ratio``: every value in [0, 1.4) -- a/R, not a/D or percent (0 is a point contact;
      digitised pairs pass the coalescence limit 1.26 by a few per cent).
    * ``temperature``: the first value within :data:`START_TEMPERATURE_TOLERANCE_K` of the scene's
      chamber temperature [degC], where the simulated pair starts; a file in kelvin is named as such.
    * any other observable: no check here (its scene declares what it is).

    Raises
    ------
    ConfigError
        Naming the file, the column and the offending value.
    """
    file = str(path)
    column = column or COLUMNS.get(observable)
    if observable == "neck_ratio":
        bad = np.flatnonzero((values < 0) | (values >= NECK_RATIO_MAX))
        if bad.size:
            i = int(bad[0])
            raise ConfigError(f"row {i + 1} (t = {times[i]} s): the neck ratio a/R must lie in [0, {NECK_RATIO_MAX}) "
                              "(full coalescence of equal spheres is 2^(1/3) = 1.26); is the column a/D, "
                              "or in percent?", file=file, key=column, value=float(values[i]))
    elif observable == "temperature":
        first, chamber = float(values[0]), float(chamber_temperature_C)
        offset = first - chamber
        if abs(offset) > START_TEMPERATURE_TOLERANCE_K:
            hint = ""
            if abs(offset - KELVIN) <= START_TEMPERATURE_TOLERANCE_K:
                hint = (f"; it is the chamber temperature in kelvin ({chamber + KELVIN:.2f} K): the file looks like "
                        f"kelvin, but {column} must be in degC (subtract 273.15)")
            raise ConfigError(f"the first temperature (t = {times[0]} s) is {offset:+.2f} K from the chamber "
                              f"temperature {chamber} degC (scene.chamber_temperature_C), where the simulated "
                              f"pair starts; expected within {START_TEMPERATURE_TOLERANCE_K} K, in degC{hint}",
                              file=file, key=column, value=first)

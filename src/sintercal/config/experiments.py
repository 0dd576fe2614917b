"""Read measured time series (CSV) with checks that name the file, column and offending value."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ConfigError

#: observable -> CSV value column
COLUMNS = {"neck_ratio": "neck_ratio", "temperature": "temperature_C"}


def read_series(path: str | Path, observable: str) -> tuple[np.ndarray, np.ndarray]:
    """Read ``time_s`` and the observable's column from a CSV file.

    Returns
    -------
    times : ndarray
        Strictly increasing times [s].
    values : ndarray
        Neck ratio a/R [-] or temperature [degC], as in the file.
    """
    path = Path(path)
    column = COLUMNS[observable]
    if not path.is_file():
        raise ConfigError("data file not found", file=str(path))
    try:
        frame = pd.read_csv(path, comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not a readable CSV file: {exc}", file=str(path)) from None
    for col in ("time_s", column):
        if col not in frame.columns:
            raise ConfigError(f"missing column {col!r}; columns are {list(frame.columns)}", file=str(path), key=col)
    try:
        times = frame["time_s"].to_numpy(dtype=float)
        values = frame[column].to_numpy(dtype=float)
    except ValueError as exc:
        raise ConfigError(f"non-numeric entry: {exc}", file=str(path)) from None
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

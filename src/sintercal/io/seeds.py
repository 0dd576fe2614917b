"""Deterministic seeds for pipeline jobs (numpy ``SeedSequence``; nothing time-dependent)."""

from __future__ import annotations

import zlib

import numpy as np

from ..errors import ConfigError

#: Largest root seed: the HDF5 and NetCDF outputs store it as a signed 64-bit integer.
MAX_SEED = 2**63 - 1
#: Named streams so that different job kinds never share a seed.
STREAMS = {"calibration": 0, "raytrace": 1, "dem": 2, "predictive": 3}


def _key(part) -> int:
    if isinstance(part, (int, np.integer)) and not isinstance(part, bool):
        return int(part)
    return zlib.crc32(str(part).encode("utf-8"))  # stable across processes (unlike hash())


def job_seed(seed: int, case: str, stream: str, *indices: int) -> int:
    """A 31-bit seed for one job.

    Parameters
    ----------
    seed : int
        The config's root seed, in [0, :data:`MAX_SEED`].
    case : str
        Case name (hashed with CRC-32, stable across runs and machines).
    stream : str
        One of :data:`STREAMS`.
    indices : int
        Further keys, e.g. ``(iteration, batch)``.

    Returns
    -------
    int
        ``SeedSequence(seed, spawn_key=(crc32(case), stream, *indices)).generate_state(1)[0]``
        masked to 31 bits.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"must be an integer in [0, {MAX_SEED}] (2^63 - 1: outputs store it as a "
                          "64-bit integer)", key="seed", value=seed)
    if stream not in STREAMS:
        raise ValueError(f"unknown seed stream {stream!r}; known: {sorted(STREAMS)}")
    key = (_key(case), STREAMS[stream], *(_key(i) for i in indices))
    state = np.random.SeedSequence(int(seed), spawn_key=key).generate_state(1)[0]
    return int(state & 0x7FFFFFFF)


def case_seed(seed: int, case: str) -> int:
    """Root seed of a case's filter (iterations derive theirs via ``calibration.iteration_seeds``)."""
    return job_seed(seed, case, "calibration")

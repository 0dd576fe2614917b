"""The series a case calibrates on and the noise settings of each, as the case file gives them.

Plain data only: the noise model itself (its validation, its AR(1) steps, which series can share
one sigma) is :class:`sintercal.calibration.noise.NoiseModel`, built from :func:`noise_spec` by
:func:`sintercal.problem.observations_from_case`.
"""

from __future__ import annotations

from ..errors import ConfigError
from .case_types import Case, thaw

def noise_key(index: int, observable: str) -> str:
    """The case-file key of one series' noise block, e.g. ``experiments.2.noise.temperature``."""
    return f"experiments.{index}.noise.{observable}"


def noise_spec(case: Case, index: int, observable: str, default: dict) -> dict:
    """The noise settings of one series of a case: its ``experiments[index].noise.<observable>``
    over ``default``, the noise model its scene declares for the observable (a ``fixed`` sigma
    takes no default scale)."""
    given = thaw(case.experiments[index].noise.get(observable, {}))
    spec = dict(default)
    if given.get("kind") == "fixed":
        spec.pop("scale")
    spec.update(given)
    return spec


def counted_series(case: Case):
    """The (experiment index, observable, weight) of every measured series the case's likelihood
    counts, in file order.

    Under ``likelihood: bayesian`` a series weight is 0 (the series is dropped) or 1; any other
    weight is refused with a :class:`ConfigError` naming the case file and key (the noise model
    says how much a series counts). ``grainlearning`` takes every series with its weight.
    """
    bayesian = case.likelihood == "bayesian"
    out = []
    for i, exp in enumerate(case.experiments):
        for observable in exp.data:
            w = float(exp.weights.get(observable, 1.0))
            if bayesian and w not in (0.0, 1.0):
                raise ConfigError("the bayesian likelihood takes no series weights (0 drops a "
                                  "series); set the series' noise model instead, or use "
                                  "likelihood: grainlearning", file=case.source_file,
                                  key=f"experiments.{i}.weights.{observable}", value=w)
            if not (bayesian and w == 0.0):
                out.append((i, observable, w))
    return out

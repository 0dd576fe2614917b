"""A series weight scales its chi-square (0 drops it); unlike inverse weights it is not normalised."""

import numpy as np
import pytest

from sintercal.calibration import Experiment, Observations
from sintercal.calibration.likelihood import compute_misfit
from sintercal.errors import InputError


def _misfit(weight_b):
    t = np.linspace(0.0, 1.0, 5)
    a = Experiment("a", t, ("y",), 1.0 + t)
    b = Experiment("b", t, ("y",), 2.0 + t, weight=weight_b)
    sims = {"a": (t, np.stack([1.1 + t, 1.0 + t])[:, None, :]),
            "b": (t, np.stack([2.0 + t, 2.3 + t])[:, None, :])}
    return compute_misfit(Observations([a, b]), sims, 2)


def test_series_weight_scales_its_chi2():
    one, two, zero = _misfit(1.0), _misfit(2.0), _misfit(0.0)
    chi_b_one = one.chi2 - zero.chi2  # b's contribution at weight 1
    np.testing.assert_allclose(two.chi2 - zero.chi2, 2.0 * chi_b_one, rtol=1e-12)
    assert chi_b_one[1] > 0 and chi_b_one[0] == pytest.approx(0.0, abs=1e-15)
    assert zero.n_data == 5 and one.n_data == 10


def test_negative_series_weight_is_refused():
    with pytest.raises(InputError, match="weight"):
        Experiment("a", [0.0, 1.0], ("y",), [1.0, 2.0], weight=-1.0)

import numpy as np
import pytest
from scipy import stats

from sb3_robust_cl.noise.sampling import (
    check_std,
    check_truncate,
    truncated_normal,
    truncated_normal_std,
)


def test_bounds_std_and_mean():
    rng = np.random.default_rng(0)
    x = truncated_normal(rng, (200_000,), 0.5, 2.0)
    assert np.abs(x).max() <= 1.0
    assert abs(x.std() - 0.8796 * 0.5) < 0.003
    assert abs(x.mean()) < 0.003
    assert truncated_normal_std(2.0) == pytest.approx(0.8796, abs=1e-4)


@pytest.mark.parametrize("truncate", [1.0, 2.0, 3.0])
def test_matches_scipy_truncnorm(truncate):
    rng = np.random.default_rng(1)
    x = truncated_normal(rng, (20_000,), 1.5, truncate)
    result = stats.kstest(x, stats.truncnorm(-truncate, truncate, scale=1.5).cdf)
    assert result.pvalue > 0.01
    # and is clearly not a clipped normal: no mass sits on the bound
    assert np.mean(np.isclose(np.abs(x), truncate * 1.5)) < 1e-3


def test_zero_std_is_zero_and_seeded_streams_repeat():
    assert not truncated_normal(np.random.default_rng(0), (5, 3), 0.0).any()
    a = truncated_normal(np.random.default_rng(7), (4, 4), 1.0)
    b = truncated_normal(np.random.default_rng(7), (4, 4), 1.0)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "x"])
def test_bad_std(bad):
    with pytest.raises(ValueError, match="`std`"):
        check_std(bad)


@pytest.mark.parametrize("bad", [0, -1.0, float("nan")])
def test_bad_truncate(bad):
    with pytest.raises(ValueError, match="`truncate`.*" + str(bad).replace("-", "\\-")):
        check_truncate(bad)

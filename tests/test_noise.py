import numpy as np
import pytest
from scipy import stats

from sb3_robust_cl.noise.compiled import compiled_block_draw, use_compiled
from sb3_robust_cl.noise.sampling import (
    LAYERS,
    TruncatedNormalStream,
    _ziggurat,
    check_std,
    check_truncate,
    draw_unit_truncated_normal,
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


@pytest.mark.parametrize("truncate", [0.05, 0.7, 2.0, 3.5, 7.0])
def test_the_ziggurat_draw_is_the_truncated_normal_to_fine_bins(truncate):
    """Four million samples against scipy's truncated normal in 200 bins (a chi-square test
    sees a bias of about 1 % in one bin), and symmetric about 0."""
    rng = np.random.default_rng(2)
    x = np.concatenate([draw_unit_truncated_normal(rng, 1 << 20, truncate) for _ in range(4)])
    assert x.dtype == np.float32 and len(x) == 4 << 20
    assert np.abs(x).max() <= truncate
    exact = stats.truncnorm(-truncate, truncate)
    edges = np.linspace(-truncate, truncate, 201)
    counts, _ = np.histogram(x, edges)
    expected = np.diff(exact.cdf(edges)) * len(x)
    assert stats.chisquare(counts, expected * len(x) / expected.sum()).pvalue > 0.001
    assert abs(x.mean()) < 4 * exact.std() / np.sqrt(len(x))


@pytest.mark.parametrize("truncate", [0.05, 2.0, 7.0])
def test_the_ziggurat_rectangles_have_equal_areas_and_cover_the_curve(truncate):
    table = _ziggurat(truncate)
    widths, heights = table.widths, table.heights
    areas = widths[:-1] * np.diff(heights)
    assert len(areas) == LAYERS and np.allclose(areas, areas[0], rtol=1e-9)
    assert heights[0] == 0 and heights[-1] == 1 and widths.max() == truncate
    # each rectangle reaches the curve at its lower edge: the region is covered
    inside = np.minimum(truncate, np.sqrt(-2 * np.log(np.maximum(heights[1:-1], 1e-300))))
    assert np.all(widths[1:-1] >= inside - 1e-12)
    # the largest position kept without a test gives a float32 |x| inside the layer's core
    core, scale = table.core[0::2], table.signed_scale[0::2]
    assert np.array_equal(table.core[1::2], core) and np.array_equal(
        table.signed_scale[1::2], -scale
    )
    largest = np.maximum(core - 1, 0).astype(np.float32) * scale
    assert np.all((largest < widths[1:]) | (core == 0)) and core[-1] == 0


@pytest.mark.parametrize("truncate", [0.05, 1.0, 2.0, 3.5])
def test_the_compiled_draw_gives_the_numpy_draws_samples_bit_for_bit(truncate):
    """numba is in the test lock: the compiled draw must be there, and give the same float32
    samples and leave the generator in the same state as the numpy draw, whether it fills
    a block in place (a stream's refill) or a fresh array."""
    assert compiled_block_draw(np.random.default_rng(0)) is not None
    for seed in range(12):
        for n in (1, 2, 3, 31, 1000, 16_384):
            fast, reference = np.random.default_rng(seed), np.random.default_rng(seed)
            a = draw_unit_truncated_normal(fast, n, truncate)
            b = draw_unit_truncated_normal(reference, n, truncate, numpy_only=True)
            assert a.dtype == b.dtype == np.float32 and a.tobytes() == b.tobytes(), (seed, n)
            assert fast.bit_generator.state == reference.bit_generator.state
    streams = [TruncatedNormalStream(np.random.default_rng(9), truncate) for _ in range(2)]
    compiled = np.concatenate([streams[0].take(3456) for _ in range(12)])
    use_compiled(False)
    try:
        numpy_draw = np.concatenate([streams[1].take(3456) for _ in range(12)])
    finally:
        use_compiled(True)
    assert compiled.tobytes() == numpy_draw.tobytes()


def test_other_bit_generators_take_the_numpy_draw():
    rng = np.random.Generator(np.random.Philox(3))
    assert compiled_block_draw(rng) is None
    x = draw_unit_truncated_normal(rng, 5000, 2.0)
    y = draw_unit_truncated_normal(np.random.Generator(np.random.Philox(3)), 5000, 2.0)
    assert np.array_equal(x, y) and np.abs(x).max() <= 2.0


def test_the_noise_wrappers_step_the_same_with_either_draw():
    import sb3_robust_cl

    def steps(noise):
        venv = sb3_robust_cl.make_vec_env("simple_spread_v3", 4, seed=0, noise=noise)
        actions = np.random.default_rng(1).integers(0, 5, (120, venv.num_envs))
        out = [venv.reset()]
        for a in actions:
            obs, rewards, dones, infos = venv.step(a)
            out += [obs, rewards] + [
                infos[i]["terminal_observation"] for i in np.flatnonzero(dones)
            ]
        return b"".join(np.ascontiguousarray(x).tobytes() for x in out)

    for noise in ({"obs": 0.5, "action": 0.5, "reward": 5.0}, {"obs": (0.0, 0.5), "dynamics": 0.2}):
        compiled = steps(noise)
        use_compiled(False)
        try:
            assert steps(noise) == compiled, noise
        finally:
            use_compiled(True)


def test_the_stream_hands_out_the_draws_in_order_across_refills():
    def takes(seed):
        stream = TruncatedNormalStream(np.random.default_rng(seed), 2.0, block=1000)
        return [stream.take(n).copy() for n in (300, 900, 2500, 1, 7)]

    first, again = takes(5), takes(5)
    assert all(a.dtype == np.float32 and np.array_equal(a, b) for a, b in zip(first, again))
    # the second take starts with what the first block had left (its 700 samples, in order)
    block = TruncatedNormalStream(np.random.default_rng(5), 2.0, block=1000).take(1000)
    assert np.array_equal(first[0], block[:300]) and np.array_equal(first[1][:700], block[300:])
    assert not np.array_equal(takes(6)[0], first[0])


def test_scaled_takes_are_the_takes_times_the_level_across_refills_and_level_changes():
    """``take_scaled(n, s)`` hands out the samples ``take(n) * s`` would, bit for bit, in the
    same order, whether the level stays, changes mid-block, or a take crosses a refill."""
    plain = TruncatedNormalStream(np.random.default_rng(3), 2.0, block=1000)
    scaled = TruncatedNormalStream(np.random.default_rng(3), 2.0, block=1000)
    plan = [(10, 0.5), (100, 0.5), (950, 0.5), (10, 0.5)]  # the level kept after a refill
    plan += [(300, 0.5), (300, 0.5), (500, 0.5), (10, 2.0), (999, 2.0), (1, 0.25), (2500, 0.25)]
    plan += [(7, 0.25), (0, 1.0), (40, 1.5), (2000, 1.5), (0, 1.5), (300, 0.5), (800, 0.5)]
    for step, (n, level) in enumerate(plan):
        if step == 8:  # a plain take in between moves both streams alike
            assert np.array_equal(plain.take(13), scaled.take(13))
        want = plain.take(n) * np.float32(level)
        got = scaled.take_scaled(n, np.float32(level))
        assert got.dtype == np.float32 and got.tobytes() == want.tobytes(), step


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

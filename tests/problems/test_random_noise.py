"""The random noise kinds: a counter-based stream (Philox4x64-10) of (seed, row, component),
one row per sampling period, checked against numpy's Philox bit for bit."""

from __future__ import annotations

import time

import numpy as np
import pytest

from bench import matrix as matrices
from bench.assembly import build
from problems import noise
from problems.errors import ConfigError
from problems.philox import philox

KINDS = ["random-uniform", "random-gaussian"]
_U64 = np.uint64


def _block(counter, key) -> np.ndarray:
    out = np.empty(4, dtype=np.uint64)
    philox(*(_U64(c) for c in counter), _U64(key[0]), _U64(key[1]), out)
    return out


def test_the_kernel_is_numpys_philox(rng):
    """numpy's Philox(key, counter=c) increments its counter before each block: its first
    four draws are the block at c + 1, its next four that at c + 2 (with the carry)."""
    for _ in range(200):
        key = rng.integers(0, 2**64, 2, dtype=np.uint64)
        counter = rng.integers(0, 2**64, 4, dtype=np.uint64)
        counter[0] = _U64(2**64 - 1) if rng.random() < 0.2 else counter[0]  # a carry next
        draws = np.random.Philox(key=key, counter=counter).random_raw(8)
        value = sum(int(c) << (64 * i) for i, c in enumerate(counter))  # 256-bit counter
        for offset, drawn in ((1, draws[:4]), (2, draws[4:])):
            after = (value + offset) % 2**256
            np.testing.assert_array_equal(
                drawn, _block([(after >> (64 * i)) % 2**64 for i in range(4)], key)
            )


@pytest.mark.parametrize("seed", [0, 7, 123456789])
def test_rows_are_numpys_philox_stream_of_the_seed(seed):
    """Component i of row k: word i mod 4 of the block at counter (k, i // 4, 0, 0) under
    the key of numpy's Philox(seed); uniforms as numpy's Generator.random makes them."""
    key = np.random.Philox(seed).state["state"]["key"]
    signal = noise.load("random-uniform", scale=1.0, seed=seed)
    for k in (1, 2, 999, 8000):
        row = signal.sample(k * 1e-3, 11)
        for j in range(3):
            bits = np.random.Philox(key=key, counter=[k - 1, j, 0, 0])
            expected = np.random.Generator(bits).random(4)
            np.testing.assert_array_equal(row[4 * j : 4 * j + 4], expected[: len(row[4 * j :])])


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("size", [6, 9, 12])
def test_sample_is_the_grid_row_bit_for_bit(kind, size, rng):
    signal = noise.load(kind, seed=5, period=1e-3)
    times = np.arange(8001) * 1e-3
    grid = signal.samples(times, size)
    assert grid.shape == (8001, size)
    for k in rng.integers(0, 8001, 40):
        np.testing.assert_array_equal(signal.sample(times[k], size), grid[k])
    # in any order, and a row taken alone
    order = rng.permutation(8001)[:50]
    np.testing.assert_array_equal(signal.samples(times[order], size), grid[order])


@pytest.mark.parametrize("kind", KINDS)
def test_a_smaller_size_is_the_first_components(kind):
    """The state channel's n components are the rate channel's first n."""
    times = np.arange(100) * 1e-3
    rate = noise.load(kind, seed=2, channel="rate").samples(times, 9)
    state = noise.load(kind, seed=2, channel="state").samples(times, 6)
    np.testing.assert_array_equal(state, rate[:, :6])
    q = np.zeros(6)
    np.testing.assert_array_equal(
        noise.load(kind, seed=2, channel="state").perturb_state(q, times[7]), rate[7, :6]
    )


@pytest.mark.parametrize("kind", KINDS)
def test_seeds_differ_and_repeat(kind):
    times = np.arange(2000) * 1e-3
    rows = [noise.load(kind, seed=s).samples(times, 9).ravel() for s in range(6)]
    np.testing.assert_array_equal(rows[3], noise.load(kind, seed=3).samples(times, 9).ravel())
    for a in range(6):
        for b in range(a + 1, 6):
            assert not np.any(rows[a] == rows[b])
            assert abs(np.corrcoef(rows[a], rows[b])[0, 1]) < 0.03


def test_gaussian_moments():
    values = noise.load("random-gaussian", scale=0.1, seed=11).samples(np.arange(8001) * 1e-3, 9)
    z = values.ravel() / 0.1
    assert np.all(np.isfinite(z))
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1.0) < 0.01
    assert abs(np.mean(z**3)) < 0.05 and abs(np.mean(z**4) - 3.0) < 0.1
    # per component and over time alike: no component or stretch is off
    assert np.all(np.abs(values.mean(axis=0)) < 0.1 * 0.05)
    lag = np.corrcoef(z.reshape(-1, 9)[1:].ravel(), z.reshape(-1, 9)[:-1].ravel())[0, 1]
    assert abs(lag) < 0.02


def test_uniform_range_and_moments():
    values = noise.load("random-uniform", scale=0.1, seed=4).samples(np.arange(8001) * 1e-3, 9)
    assert values.min() >= 0.0 and values.max() < 0.1
    assert values.mean() == pytest.approx(0.05, abs=0.001)
    assert values.std() == pytest.approx(0.1 / np.sqrt(12), rel=0.01)


@pytest.mark.parametrize("kind", KINDS)
def test_an_8000_step_cell_samples_in_under_5_ms(kind):
    signal = noise.load(kind, seed=1)
    times = np.arange(8001) * 1e-3
    signal.samples(times, 9)  # compiled, scipy imported
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        signal.samples(times, 9)
        best = min(best, time.perf_counter() - start)
    assert best < 5e-3


@pytest.mark.parametrize("kind", KINDS)
def test_one_sample_per_period(kind):
    """Row round(t / period): times in one period share a sample; a sub-nanosecond
    period does not repeat samples (the old key, integer nanoseconds, did)."""
    signal = noise.load(kind, seed=9, period=1e-3)
    np.testing.assert_array_equal(signal.sample(0.0021, 9), signal.sample(0.0019, 9))
    assert not np.any(signal.sample(0.002, 9) == signal.sample(0.003, 9))
    fine = noise.load(kind, seed=9, period=1e-10)
    rows = fine.samples(np.arange(1000) * 1e-10, 9)
    assert len(np.unique(rows, axis=0)) == 1000
    np.testing.assert_array_equal(fine.sample(37e-10, 9), rows[37])


def test_the_scenarios_period_reaches_the_noise():
    document = {
        "settings": {"duration": 0.01, "period": 5e-4, "seed": 3},
        "scenarios": [{"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
                       "modes": ["closed-loop"], "noises": [{"kind": "random-gaussian"}]}],
        "solvers": [{"name": "exact"}],
    }  # fmt: skip
    scenario = matrices.parse(document, "<test>").jobs()[0].scenario
    signal = build(scenario).noise
    assert (signal.period, signal.seed) == (5e-4, 3)


@pytest.mark.parametrize("period", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_period(period):
    with pytest.raises(ConfigError, match="period must be"):
        noise.load("random-uniform", period=period)


def test_times_out_of_the_streams_range():
    with pytest.raises(ValueError, match="out of range"):
        noise.load("random-uniform", period=1e-20).sample(1e3, 9)


def test_what_a_noise_works_out_once_follows_its_fields():
    import dataclasses
    import pickle

    signal = noise.load("harmonic", channel="value")
    assert (signal.perturbs_data, signal.perturbs_state) == (True, False)
    assert signal.label == "harmonic x1.5 on value"
    state = dataclasses.replace(signal, channel="state", scale=0.5)
    assert (state.perturbs_data, state.perturbs_state) == (False, True)
    assert state.label == "harmonic x0.5 on state"
    again = pickle.loads(pickle.dumps(state))
    assert again == state and again.label == state.label and again.perturbs_state
    assert noise.load("none").perturbs_data is False

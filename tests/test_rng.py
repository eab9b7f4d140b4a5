"""gyrover._rng: Philox-4x32-10 against the Random123 known answers, the Box-Muller
normals (moments, distribution, independence across channels, counters and seeds), the
same bits in numpy and numba, and determinism."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy import stats

from gyrover._rng import normal_k, philox4x32_k, seed_for, uniform_k

U = np.uint64
M = 0xFFFFFFFF

# Random123 kat_vectors: philox4x32 10 rounds (counter words, key words, result words)
KAT = [
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((M, M, M, M), (M, M), (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    (
        (0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344),
        (0xA4093822, 0x299F31D0),
        (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1),
    ),
]


@njit(cache=False)
def _philox_nb(c, k):
    return philox4x32_k(c[0], c[1], c[2], c[3], k[0], k[1])


@njit(cache=False)
def _normal_nb(seeds, counter, channel):
    out = np.empty(seeds.size)
    for i in range(seeds.size):
        out[i] = normal_k(seeds[i], counter, channel)
    return out


@pytest.mark.parametrize("ctr, key, want", KAT)
def test_philox_known_answers_numpy_and_numba(ctr, key, want):
    got = philox4x32_k(*map(U, ctr), *map(U, key))
    assert [int(w) for w in got] == list(want)
    got_nb = _philox_nb(np.array(ctr, dtype=np.uint64), np.array(key, dtype=np.uint64))
    assert [int(w) for w in got_nb] == list(want)


def _draws(n=100_000, counter=3, channel=1, base=5):
    return normal_k(seed_for(base, np.arange(n)), counter, channel)


def test_normal_same_bits_in_numpy_and_numba_and_deterministic():
    sd = seed_for(9, np.arange(20_000))
    a = normal_k(sd, 17, 4)
    np.testing.assert_array_equal(_normal_nb(sd, 17, 4), a)
    np.testing.assert_array_equal(normal_k(sd, 17, 4), a)
    # scalar calls give the element of the array call
    assert normal_k(sd[123], 17, 4) == a[123]


def test_normal_moments_and_distribution():
    x = _draws()
    # 10^5 draws: standard errors 0.0032 (mean), 0.0022 (std), 0.0077 (skew), 0.015 (kurt)
    assert abs(x.mean()) < 0.012 and abs(x.std() - 1.0) < 0.008
    assert abs(stats.skew(x)) < 0.03 and abs(stats.kurtosis(x)) < 0.06
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # tail frequencies beyond 2 and 3 sigma (expected 4.55 % and 0.27 %)
    assert np.mean(np.abs(x) > 2) == pytest.approx(0.0455, abs=0.003)
    assert np.mean(np.abs(x) > 3) == pytest.approx(0.0027, abs=0.0008)


def test_the_distribution_checks_can_fail():
    # a uniform of unit variance passes the mean/std bounds but not the shape tests
    x = (np.random.default_rng(0).uniform(size=100_000) - 0.5) * np.sqrt(12)
    assert abs(x.std() - 1.0) < 0.008
    assert stats.kstest(x, "norm").pvalue < 1e-3 and abs(stats.kurtosis(x)) > 0.06


def test_independence_across_channels_counters_seeds():
    a = _draws()
    others = [
        _draws(channel=2),
        _draws(counter=4),
        _draws(base=6),
        _draws(channel=1 + 2**20),
        _draws(counter=3 + 2**32),
    ]
    for b in others:
        assert abs(np.corrcoef(a, b)[0, 1]) < 0.012  # 3.8 standard errors
        assert not np.array_equal(a, b)
    # successive samples of one run: no lag-1 correlation
    sd = seed_for(5, np.arange(1))
    run = np.array([normal_k(sd[0], k, 1) for k in range(20_000)])
    assert abs(np.corrcoef(run[:-1], run[1:])[0, 1]) < 0.03


def test_seed_sensitivity_one_bit():
    # flipping one bit of the seed (low or high word) changes every draw
    sd = seed_for(5, np.arange(20_000))
    a = normal_k(sd, 3, 1)
    for bit in (0, 31, 32, 63):
        b = normal_k(sd ^ U(1 << bit), 3, 1)
        assert np.mean(a == b) < 1e-3
        assert abs(np.corrcoef(a, b)[0, 1]) < 0.03


def test_uniform_k_in_range_and_uniform():
    # the study's start draws keep their generator (SplitMix64, wrapping uint64 products)
    with np.errstate(over="ignore"):
        u = uniform_k(seed_for(1, np.arange(4)), 0, 0)
        v = uniform_k(seed_for(2, np.arange(50_000)), 7, 3)
    assert np.all((u > 0) & (u < 1))
    assert stats.kstest(v, "uniform").pvalue > 1e-3

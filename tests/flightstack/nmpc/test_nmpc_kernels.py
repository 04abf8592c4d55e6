"""The NMPC's compiled per-tick kernels give numpy's answers to the last bit (compared as
raw bytes, so a -0.0 or a NaN payload counts) on random data and on the edge cases."""
import math

import numpy as np
import pytest

from flightstack.lib.nmpc import kernels
from flightstack.lib.nmpc.controller import sample_reference
from flightstack.topics import ReferenceTrajectory


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def numpy_sample(ts, p, v, yaw, t):
    """The numpy path, written out: np.interp per column, np.unwrap'd yaw."""
    if ts.size == 1:
        n = t.size
        return np.tile(p[0], (n, 1)), np.tile(v[0], (n, 1)), np.full(n, yaw[0])
    P = np.column_stack([np.interp(t, ts, p[:, i]) for i in range(3)])
    V = np.column_stack([np.interp(t, ts, v[:, i]) for i in range(3)])
    return P, V, np.interp(t, ts, np.unwrap(yaw))


def kernel_sample(ts, p, v, yaw, t):
    P, V, Y = np.empty((t.size, 3)), np.empty((t.size, 3)), np.empty(t.size)
    assert kernels.sample_reference(ts, p, v, yaw, t, P, V, Y)
    return P, V, Y


def random_reference(rng, n):
    ts = np.cumsum(rng.uniform(1e3, 2e5, n)) + rng.uniform(-1e6, 1e6)
    ts[1::3] = np.round(ts[1::3])  # integer-valued times, as the navigator's microseconds
    p, v = rng.normal(0, 20, (n, 3)), rng.normal(0, 5, (n, 3))
    yaw = rng.uniform(-math.pi, math.pi, n) + rng.choice([0.0, 2 * math.pi, -4 * math.pi], n)
    return ts, p, v, yaw


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 40])
def test_sampling_matches_numpy_on_random_references(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        ts, p, v, yaw = random_reference(rng, n)
        # before, inside and beyond both ends, and every sample time exactly
        t = np.concatenate([np.linspace(ts[0] - 3e5, ts[-1] + 3e5, 21), ts, rng.uniform(ts[0], ts[-1], 9)])
        for got, want in zip(kernel_sample(ts, p, v, yaw, t), numpy_sample(ts, p, v, yaw, t)):
            assert same_bits(got, want)


def test_sampling_edge_cases_match_numpy():
    ts = np.array([0.0, 1e6, 3e6, 3.001e6])
    p = np.array([[0, 0, -5.0], [0, 0, -5.0], [10, 0, -5.0], [10, -0.0, -5.0]])
    v = np.array([[0, 0, 0.0], [5, 0, 0], [5, 0, 0], [0, 0, 0]])
    cases = {
        "yaw wrapping across +-pi": np.array([3.1, -3.1, 3.0, -2.9]),
        "a jump of exactly pi": np.array([0.0, math.pi, 0.0, -math.pi]),
        "a jump of exactly -pi, then 2 pi": np.array([0.5, 0.5 - math.pi, 0.5 + math.pi, 0.5]),
        "turns beyond 2 pi": np.array([0.0, 7.0, 14.0, -20.0]),
    }
    t = np.array([-1e9, -1.0, 0.0, 0.5, 1e6, 2e6, 3e6, 3.0005e6, 3.001e6, 3.0010001e6, 1e12])
    for name, yaw in cases.items():
        for got, want in zip(kernel_sample(ts, p, v, yaw, t), numpy_sample(ts, p, v, yaw, t)):
            assert same_bits(got, want), name
    # non-finite positions take numpy's interpolation (its NaN retry from the right end)
    p2 = p.copy()
    p2[1, 0], p2[2, 1] = np.inf, np.nan
    for got, want in zip(kernel_sample(ts, p2, v, cases["turns beyond 2 pi"], t),
                         numpy_sample(ts, p2, v, cases["turns beyond 2 pi"], t)):
        assert same_bits(got, want)
    # a NaN query time: numpy returns it
    tn = np.array([np.nan, 1e6])
    assert same_bits(kernel_sample(ts, p, v, cases["turns beyond 2 pi"], tn)[0],
                     numpy_sample(ts, p, v, cases["turns beyond 2 pi"], tn)[0])


def test_sampling_declines_what_it_does_not_cover():
    ts, p, v = np.array([0.0, 1.0, 1.0]), np.zeros((3, 3)), np.zeros((3, 3))
    out = np.empty((2, 3)), np.empty((2, 3)), np.empty(2)
    assert not kernels.sample_reference(ts, p, v, np.zeros(3), np.zeros(2), *out)  # repeated time
    assert not kernels.sample_reference(np.array([0.0, 1.0, 2.0]), p, v, np.array([0, np.nan, 1.0]),
                                        np.zeros(2), *out)  # yaw free somewhere


def test_sample_reference_keeps_the_numpy_path_for_free_yaw_and_odd_inputs():
    t = np.array([0.0, 5e5, 1e6, 2e6])
    # NaN yaw (free) at the second sample: NaN wherever the nearest later sample is free
    ref = ReferenceTrajectory(0, np.array([0, 1_000_000, 2_000_000]), np.zeros((3, 3)), np.zeros((3, 3)),
                              np.array([0.0, np.nan, 1.0]))
    h = sample_reference(ref, t)
    assert np.isnan(h.yaw[1]) and np.isnan(h.yaw[2]) and h.yaw[0] == 0.0 and h.yaw[3] == 1.0
    # times that do not increase: numpy's answer, whatever it is
    ts = np.array([0.0, 2e6, 1e6])
    p = np.arange(9.0).reshape(3, 3)
    h = sample_reference(ReferenceTrajectory(0, ts, p, p, np.zeros(3)), t)
    assert same_bits(h.p_N, numpy_sample(ts, p, p, np.zeros(3), t)[0])
    # read-only, non-contiguous input arrays: the same numbers as contiguous ones
    ts, p, v, yaw = random_reference(np.random.default_rng(7), 6)
    pw = np.repeat(p, 2, axis=1)[:, ::2]
    v.flags.writeable = False
    h = sample_reference(ReferenceTrajectory(0, ts, pw, v, yaw), ts[:4] + 1.0)
    for got, want in zip((h.p_N, h.v_N, h.yaw), numpy_sample(ts, p, v, yaw, ts[:4] + 1.0)):
        assert same_bits(got, want)
    with pytest.raises(ValueError):  # lengths that disagree are refused, as np.interp does
        sample_reference(ReferenceTrajectory(0, np.array([0, 1]), np.zeros((3, 3)), np.zeros((3, 3)),
                                             np.zeros(3)), t)


def test_reference_yaw_fill_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(200):
        P, V = rng.normal(0, 9, (21, 3)), rng.normal(0, 3, (21, 3))
        Y = rng.uniform(-20, 20, 21)
        Y[:3] = [math.pi, -math.pi, 0.0]
        yaw0 = float(rng.choice([rng.uniform(-9, 9), math.pi, -math.pi, 0.0]))
        X = np.zeros((21, 26))
        assert kernels.fill_xref(X, P, V, Y, yaw0, 0, 13, 5)
        want = np.zeros((21, 26))
        want[:, 0:3], want[:, 13:16] = P, V
        want[:, 5] = yaw0 + np.mod(Y - yaw0 + np.pi, 2 * np.pi) - np.pi
        assert same_bits(X, want)
    Y[4] = np.nan
    X = np.zeros((21, 26))
    assert not kernels.fill_xref(X, P, V, Y, 0.0, 0, 13, 5) and not X[:, 5].any()


def test_shift_matches_numpy_fancy_indexing():
    rng = np.random.default_rng(4)
    t = np.concatenate([[0.0], np.cumsum(np.full(20, 0.05))])
    for tau in (0.01, 0.05, 0.07, 0.5, 2.0):
        ts = np.minimum(t + tau, t[-1])
        j = np.clip(np.searchsorted(t, ts, side="right"), 1, len(t) - 1)
        w = (ts - t[j - 1]) / (t[j] - t[j - 1])
        ju = np.minimum(j[:-1] - 1, len(t) - 2)
        jc = np.clip(j[1:] - 2, 0, len(t) - 2)
        X, U, au, ac = rng.normal(size=(21, 26)), rng.normal(size=(20, 12)), rng.normal(size=(20, 12)), \
            rng.normal(size=(20, 14))
        want = (X[j - 1] + w[:, None] * (X[j] - X[j - 1]), U[ju], au[ju], ac[jc])
        kernels.shift_iterate(X, U, au, ac, j - 1, j, w, ju, jc)
        for got, exp in zip((X, U, au, ac), want):
            assert same_bits(got, exp)


def test_step_size_and_clips_match_numpy():
    rng = np.random.default_rng(5)
    X, Xb = rng.normal(size=(21, 26)), rng.normal(size=(21, 26))
    assert kernels.max_abs_change(X, Xb, 3, 6) == np.abs(X[:, 3:6] - Xb[:, 3:6]).max()
    X[7, 4] = np.nan
    assert math.isnan(kernels.max_abs_change(X, Xb, 3, 6))
    U = rng.normal(size=(20, 12))
    U[0, :4] = [-0.0, 0.0, np.nan, 1e300]
    lo, hi = np.full(12, -0.5), np.full(12, 0.5)
    lo[:2] = 0.0
    U[1, :4] = [-0.0, 0.0, 5.0, -5.0]
    # numpy's two loops part on ties of signed zeros: scalar bounds keep x, arrays give the bound
    for a, b in ((0.0, 0.3), (-0.0, 0.0), (-1.0, -0.0), (0.3, 0.1), (np.nan, 1.0), (0.0, np.nan)):
        out = np.empty((20, 4))
        kernels.clip_columns(U, 0, a, b, out)
        assert same_bits(out, np.clip(U[:, 0:4], a, b))
    U[2, :4] = [0.0, -0.0, 0.0, -0.0]
    lo[2:4], hi[0] = -0.0, -0.0
    lo.flags.writeable = hi.flags.writeable = False  # as the OCP hands them out
    want = np.clip(U, lo, hi)
    kernels.clip_rows(U, lo, hi)
    assert same_bits(U, want)


def test_finiteness_checks_agree_with_numpy_and_all_finite():
    from flightstack.lib.finite import all_finite
    from flightstack.lib.nmpc.controller import _finite
    from flightstack.lib.nmpc.ocp import HorizonReference
    P, V, Y = np.zeros((21, 3)), np.ones((21, 3)), np.zeros(21)
    assert HorizonReference(P, V, Y).is_finite()
    Y[3] = np.nan  # free yaw is finite enough
    assert HorizonReference(P, V, Y).is_finite()
    for arr, i, bad in ((Y, 4, np.inf), (P, (2, 1), np.nan), (V, (20, 2), -np.inf)):
        arr[i] = bad
        assert not HorizonReference(P, V, Y).is_finite()
        assert not HorizonReference(P.tolist(), V, Y).is_finite()  # the numpy path agrees
        arr[i] = 0.0
    U, X = np.zeros((20, 12)), np.zeros((21, 26))
    assert _finite(U, X) and kernels.finite_below((U.ravel(), X.ravel()), 1e300) == 1
    X[5, 5] = np.nan
    assert not _finite(U, X) and kernels.finite_below((U.ravel(), X.ravel()), 1e300) == 0
    state = [np.ones(n) for n in (3, 3, 4, 3, 4, 4, 4, 4)]
    assert _finite(*state)
    state[6][2] = -np.inf
    assert not _finite(*state) and not all_finite(*state)
    state[6] = [0.0, 1.0, 2.0, 3.0]  # a list: all_finite decides
    assert _finite(*state) and all_finite(*state)
    state[6] = ["a"] * 4
    assert not _finite(*state) and not all_finite(*state)
    # entries large enough for all_finite's sums to overflow: its answer, not the entries'
    X[5, 5], U[0, :2] = 0.0, 1.5e308
    assert kernels.finite_below((U.ravel(), X.ravel()), 1e300) == -1
    with np.errstate(over="ignore"):
        assert _finite(U, X) == all_finite(U, X) is False
        U[0, 1] = -1.5e308
        assert _finite(U, X) == all_finite(U, X) is True

"""Identification of a record made by an independent route: SciPy's exact discretisation of
k/(Ts+1) (zero-order hold, scipy.signal.lsim) driven by the input shifted by the dead time."""

import numpy as np
import pytest

import tandem

signal = pytest.importorskip("scipy.signal")


def scipy_record(k, h, T, dt=1e-3, n=1500, noise=0.0, seed=0):
    t = np.arange(n) * dt
    rng = np.random.default_rng(seed)
    # Steps at random times (piecewise constant, changing on samples): the ZOH is exact.
    u = np.zeros(n)
    level = 0.0
    for i in range(n):
        if i % 150 == 30:
            level = rng.choice([-1.0, 0.5, 1.0, 2.0])
        u[i] = level
    shift = round(h / dt)
    assert abs(shift * dt - h) < 1e-12
    u_delayed = np.concatenate([np.zeros(shift), u[:-shift]])
    sys = signal.lti([k], [T, 1.0])
    _, y, _ = signal.lsim(sys, u_delayed, t, interp=False)
    return t, u, y + noise * rng.standard_normal(n)


@pytest.mark.parametrize("k,h,T", [(1.0646, 0.084, 0.2471), (2.5, 0.03, 0.11)])
def test_identifies_scipy_record(k, h, T):
    t, u, y = scipy_record(k, h, T)
    r = tandem.identify(t, u, y)
    p = r.plant
    assert abs(p.k - k) < 1e-3 * k
    assert abs(p.h - h) < 1e-3
    assert abs(p.T - T) < 2e-3 * T
    assert r.fit_percent > 99.0


def test_noisy_scipy_record_within_its_intervals():
    k, h, T = 1.0646, 0.084, 0.2471
    t, u, y = scipy_record(k, h, T, noise=0.01, seed=3)
    r = tandem.identify(t, u, y)
    ci = r.ci95
    for name, truth in (("k", k), ("h", h), ("T", T)):
        lo, hi = ci[name]
        # Generous: 4 half-widths (a 95 % interval misses one time in twenty).
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        assert abs(truth - mid) < 4 * half + 1e-3, (name, truth, lo, hi)

"""tandem identify vs SciPy on the same files, same exact-delay FOPDT model.

Three synthetic records made by `tandem synth` with fixed seeds (the cases of the accuracy
tests in crates/tandem-ident/tests/accuracy.rs):

* step-1kHz:   seed-right, 1.5 s unit step at 1 kHz, 1 % output noise, offsets u0=3, y0=1.2
* steps-500Hz: seed-left, 4 s of 8 random levels at 500 Hz, 2 % noise, y0=-0.3
* dead-time:   k=0.8, h=0.3, T=0.1 (h = 3T), 3 s step at 1 kHz, 1 % noise

The SciPy model is the exact zero-order-hold discretisation of k e^{-hs}/(Ts+1) with the
delay split as h = m dt + theta (modified z-transform), run by scipy.signal.lfilter:
    y[n] = a y[n-1] + b1 u[n-1-m] + b2 u[n-2-m],  a = e^{-dt/T},
    b1 = k (1 - e^{-(dt-theta)/T}),  b2 = k (e^{-(dt-theta)/T} - e^{-dt/T}),
with u the deviation from the first input sample and y = y0 + model, i.e. the model tandem
fits. Parameters (k, h, T, y0); bounds h in [0, span/2], T in [1e-4, 2 span], k in
+-10 std(y)/std(u), y0 in [min y, max y] (data-derived, as tandem's automatic bounds).

Estimators timed (fit only, data already in memory):
* tandem: `tandem identify FILE --json`, its internal "time_s" (swarm 32 x 120 iterations,
  LM refinement), median of 5 runs; the process wall time is printed too.
* SciPy least_squares (trf, bounds) from 20 uniform random starts (seed 0), best kept.
* SciPy differential_evolution (seed 0, default popsize 15, tol 1e-8, polish=True).

Error: max(|k/k0-1|, |T/T0-1|) and |h-h0| in ms. Usage: bench/peers/run.sh ident_scipy.py
"""
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution, least_squares
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[2]
TANDEM = ROOT / "target" / "release" / "tandem"

CASES = [
    ("step-1kHz", dict(k=1.0646, h=0.084, T=0.056),
     ["--u0", "3", "--y0", "1.2", "--noise", str(0.01 * 1.0646), "--seed", "1"]),
    ("steps-500Hz", dict(k=1.1257, h=0.0954, T=0.0333),
     ["--signal", "steps", "--duration", "4", "--sample-period", "0.002", "--y0", "-0.3",
      "--noise", str(0.02 * 1.1257), "--seed", "11"]),
    ("dead-time", dict(k=0.8, h=0.3, T=0.1),
     ["--duration", "3", "--noise", str(0.01 * 0.8), "--seed", "5"]),
]


def sh(*args):
    return subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def model(p, u, dt):
    k, h, T, y0 = p
    m = int(np.floor(h / dt))
    theta = h - m * dt
    a = np.exp(-dt / T)
    e1 = np.exp(-(dt - theta) / T)
    b = np.zeros(m + 3)
    b[m + 1] = k * (1.0 - e1)
    b[m + 2] = k * (e1 - a)
    return y0 + lfilter(b, [1.0, -a], u)


def errors(p, truth):
    k, h, T = p[:3]
    rel = max(abs(k / truth["k"] - 1.0), abs(T / truth["T"] - 1.0))
    return rel, abs(h - truth["h"]) * 1e3


def fit_scipy(t, u, y):
    dt = t[1] - t[0]
    du = u - u[0]
    span = t[-1] - t[0]
    g = 10.0 * np.std(y) / max(np.std(u), 1e-12)
    lo = np.array([-g, 0.0, 1e-4, y.min()])
    hi = np.array([g, span / 2.0, 2.0 * span, y.max()])

    def res(p):
        return model(p, du, dt) - y

    def cost(p):
        r = res(p)
        return float(r @ r)

    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    best = None
    for _ in range(20):
        x0 = lo + rng.random(4) * (hi - lo)
        r = least_squares(res, x0, bounds=(lo, hi), method="trf")
        if best is None or r.cost < best.cost:
            best = r
    t_ls = time.perf_counter() - t0

    t0 = time.perf_counter()
    de = differential_evolution(cost, list(zip(lo, hi)), seed=0, tol=1e-8, polish=True)
    t_de = time.perf_counter() - t0
    return (best.x, t_ls, 2 * best.cost), (de.x, t_de, de.fun)


def main():
    sh("cargo", "build", "--release", "-q", "-p", "tandem-cli")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, truth, extra in CASES:
            path = Path(d) / f"{name}.csv"
            sh(str(TANDEM), "synth", "--k", str(truth["k"]), "--h", str(truth["h"]), "--T",
               str(truth["T"]), "--out", str(path), *extra)
            data = np.genfromtxt(path, delimiter=",", names=True)
            t, u, y = data["time"], data["input"], data["output"]
            times, walls = [], []
            for _ in range(5):
                w0 = time.perf_counter()
                out = json.loads(sh(str(TANDEM), "identify", str(path), "--json"))
                walls.append(time.perf_counter() - w0)
                times.append(out["time_s"])
            p = out["plant"]
            tan = ([p["k"], p["h"], p["T"]], statistics.median(times), out["refinement"]["cost_after"])
            ls, de = fit_scipy(t, u, y)
            rows.append((name, len(t), truth, tan, statistics.median(walls), ls, de))

    print(f"{'record':<12} {'n':>5} {'estimator':<28} {'time [s]':>9} {'ratio':>7} "
          f"{'max rel err k,T':>15} {'|h err| [ms]':>12} {'SSE':>10}")
    for name, n, truth, tan, wall, ls, de in rows:
        for label, (p, secs, sse) in [("tandem (PSO+LM)", tan), ("scipy least_squares x20", ls),
                                      ("scipy differential_evol.", de)]:
            rel, herr = errors(p, truth)
            ratio = secs / tan[1]
            print(f"{name:<12} {n:>5} {label:<28} {secs:>9.4f} {ratio:>6.1f}x "
                  f"{rel:>15.2e} {herr:>12.3f} {sse:>10.5f}")
        print(f"{'':<12} {'':>5} {'(tandem process wall time)':<28} {wall:>9.4f}")


if __name__ == "__main__":
    main()

"""`tandem tune --method fastest` against what a python-control user would write.

The problem (issue 9): the PI with the smallest 2 % settling time of the unit step, subject to
zero overshoot, for the seed plants G(s) = k e^{-hs}/(Ts+1). The python-control user replaces
the delay by a Pade approximation (order 3 and 6 here), simulates the closed loop with
`control.step_response` on a fine grid, reads settling time and overshoot from the samples, and
minimises with `scipy.optimize.differential_evolution` (seeded, so deterministic; population 8 × 2,
25 generations, a 4001-point grid) over the
same (Kp, Ki) box tandem searches, with a penalty for overshoot. No gain tolerance: the peer
solves the bare problem, so tandem is run with `--gain-tolerance 0` for a like-for-like time.

Each result is then measured on the exact-delay continuous loop by `tandem tune --method
manual --json` (converged metrics): the "exact" columns show what the Pade design really does.

Usage: bench/peers/run.sh fastest_scipy.py
"""
import json
import subprocess
import time
from pathlib import Path

import control as ct
import numpy as np
from scipy.optimize import differential_evolution

ROOT = Path(__file__).resolve().parents[2]
TANDEM = ROOT / "target" / "release" / "tandem"
PLANTS = {"seed-right": (1.0646, 0.084, 0.056), "seed-left": (1.1257, 0.0954, 0.0333)}
BAND = 0.02


def sh(*args):
    return subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def exact(plant, kp, ki):
    v = json.loads(sh(str(TANDEM), "tune", "--plant", plant, "--method", "manual", "--kp", repr(float(kp)),
                      "--ki", repr(float(ki)), "--json"))
    s = v["designs"][0]["step"]
    return (s or {}).get("overshoot_pct"), (s or {}).get("settling_time_s")


def pade_metrics(k, h, T, kp, ki, order, t):
    num, den = ct.pade(h, order)
    g = ct.tf([k], [T, 1]) * ct.tf(num, den)
    c = ct.tf([kp, ki], [1, 0])
    loop = ct.feedback(c * g, 1)
    if np.max(np.real(loop.poles())) >= 0:
        return np.inf, np.inf
    _, y = ct.step_response(loop, t)
    os = max(0.0, (np.max(y) - 1.0) * 100.0)
    out = np.nonzero(np.abs(y - 1.0) > BAND)[0]
    if len(out) == 0:
        ts = 0.0
    elif out[-1] == len(t) - 1:
        ts = np.inf
    else:
        ts = t[out[-1] + 1]
    return os, ts


def peer(k, h, T, order, box):
    t = np.linspace(0.0, 20 * (h + T), 4001)

    def cost(x):
        os, ts = pade_metrics(k, h, T, x[0], x[1], order, t)
        if not np.isfinite(ts):
            return 1e3
        return ts + 10.0 * os  # overshoot penalised: 0.1 s per 0.01 pp

    t0 = time.perf_counter()
    r = differential_evolution(cost, box, seed=1, tol=1e-8, maxiter=25, popsize=8, polish=False)
    return r.x, time.perf_counter() - t0, r.nfev


def main():
    sh("cargo", "build", "--release", "-q", "-p", "tandem-cli")
    rows = []
    print(f"{'plant':10} {'solver':30} {'time [s]':>9} {'Kp':>8} {'Ki':>8} {'exact OS [%]':>12} "
          f"{'exact ts [s]':>12} {'Pade OS [%]':>11} {'Pade ts [s]':>11}", flush=True)

    def show(r):
        f = lambda x, p: "-" if x is None else f"{x:.{p}f}"
        print(f"{r[0]:10} {r[1]:30} {r[2]:9.2f} {r[3]:8.4f} {r[4]:8.3f} {f(r[5], 3):>12} "
              f"{f(r[6], 4):>12} {f(r[7], 3):>11} {f(r[8], 4):>11}", flush=True)

    for name, (k, h, T) in PLANTS.items():
        t0 = time.perf_counter()
        v = json.loads(sh(str(TANDEM), "tune", "--plant", name, "--method", "fastest",
                          "--gain-tolerance", "0", "--json"))
        t_tandem = time.perf_counter() - t0
        d = v["designs"][0]
        box = [tuple(b) for b in d["fastest"]["search_box"]]
        box[1] = (max(box[1][0], 1e-6), box[1][1])
        rows.append((name, "tandem fastest", t_tandem, d["kp"], d["ki"],
                     d["step"]["overshoot_pct"], d["step"]["settling_time_s"], None, None))
        show(rows[-1])
        for order in (3, 6):
            (kp, ki), secs, nfev = peer(k, h, T, order, box)
            os_p, ts_p = pade_metrics(k, h, T, kp, ki, order, np.linspace(0, 20 * (h + T), 4001))
            os_e, ts_e = exact(name, kp, ki)
            rows.append((name, f"scipy DE, Pade {order} ({nfev} sims)", secs, kp, ki, os_e, ts_e, os_p, ts_p))
            show(rows[-1])


if __name__ == "__main__":
    main()

"""tandem identify at scale: wall time and peak memory of the CLI, and the optimum checked
against SciPy on the same files (issue 8 targets: 1,500-sample step <= 0.05 s of fit,
1e6 samples <= 2 s wall, 5e6 samples <= 10 s wall and <= 1 GiB peak RSS).

Records are written by `tandem synth` (seed-right plant, 1 kHz, PRBS with 50 ms decisions,
1 % noise, offsets u0 = 3 V, y0 = 1.2 rad/s). For each record:

* tandem: `tandem identify FILE --json`, the process wall time (CSV parsing included) and its
  peak resident set size (GNU time), and the fit time it reports (`time_s`); median of 3 runs.
* SciPy 1.15.3: least_squares (trf) on the exact ZOH fractional-delay model run by
  scipy.signal.lfilter (the model of ident_scipy.py), started 10 % off tandem's estimate;
  its SSE is compared with tandem's (a local check of tandem's optimum, not a global search).

Usage: bench/peers/run.sh ident_scale.py [--quick]   (--quick: skip the 5e6 record)
"""
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[2]
TANDEM = ROOT / "target" / "release" / "tandem"


def sh(*args):
    return subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def run_measured(args):
    """Wall time and peak RSS of one run. The RSS comes from GNU time (`/usr/bin/time -f %M`):
    a child's ru_maxrss would include the forked Python interpreter's pages before exec."""
    t0 = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-f", "%M", *args], cwd=ROOT, capture_output=True,
                       text=True, check=True)
    wall = time.perf_counter() - t0
    kib = int(p.stderr.strip().splitlines()[-1])
    return p.stdout, wall, kib / 1024.0  # MiB


def model(p, du, dt):
    k, h, T, y0 = p
    m = int(np.floor(h / dt))
    theta = h - m * dt
    a = np.exp(-dt / T)
    e1 = np.exp(-(dt - theta) / T)
    b = np.zeros(m + 3)
    b[m + 1] = k * (1.0 - e1)
    b[m + 2] = k * (e1 - a)
    return y0 + lfilter(b, [1.0, -a], du)


def main():
    quick = "--quick" in sys.argv
    sh("cargo", "build", "--release", "-q", "-p", "tandem-cli")
    cases = [("step 1.5 s", ["--duration", "1.5"], 1501)]
    cases.append(("PRBS 1e6", ["--signal", "prbs", "--prbs-period", "0.05", "--duration", "999.999"], 1_000_000))
    if not quick:
        cases.append(("PRBS 5e6", ["--signal", "prbs", "--prbs-period", "0.05", "--duration", "4999.999"], 5_000_000))
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, extra, n in cases:
            path = Path(d) / "rec.csv"
            sh(str(TANDEM), "synth", "--plant", "seed-right", "--u0", "3", "--y0", "1.2",
               "--noise", "0.010646", "--seed", "1", "--out", str(path), *extra)
            walls, rss, fits = [], [], []
            for _ in range(3):
                out, wall, mib = run_measured([str(TANDEM), "identify", str(path), "--json"])
                v = json.loads(out)
                walls.append(wall)
                rss.append(mib)
                fits.append(v["time_s"])
            data = np.loadtxt(path, delimiter=",", skiprows=1)
            t, u, y = data[:, 0], data[:, 1], data[:, 2]
            dt = (t[-1] - t[0]) / (len(t) - 1)
            du = u - u[0]
            p = v["plant"]
            ptan = np.array([p["k"], p["h"], p["T"], v["offsets"]["y0"]])
            sse_tan = float(np.sum((model(ptan, du, dt) - y) ** 2))
            t0 = time.perf_counter()
            r = least_squares(lambda q: model(q, du, dt) - y, ptan * np.array([1.1, 1.1, 0.9, 1.0]),
                              method="trf", x_scale="jac")
            t_ls = time.perf_counter() - t0
            rows.append((name, len(t), statistics.median(fits), statistics.median(walls), max(rss),
                         v["sse"], sse_tan, 2 * r.cost, t_ls, v["search"]["optimum_established"],
                         v["warnings"]))
    print(f"{'record':<12} {'n':>8} {'fit [s]':>8} {'wall [s]':>9} {'peak RSS [MiB]':>15} "
          f"{'SSE tandem':>12} {'SSE (scipy model)':>18} {'SSE scipy LS':>13} {'scipy [s]':>9} established")
    for name, n, fit, wall, rss, sse, sse_m, sse_ls, t_ls, est, warns in rows:
        print(f"{name:<12} {n:>8} {fit:>8.3f} {wall:>9.3f} {rss:>15.1f} {sse:>12.6e} "
              f"{sse_m:>18.6e} {sse_ls:>13.6e} {t_ls:>9.2f} {est} {warns}")


if __name__ == "__main__":
    main()

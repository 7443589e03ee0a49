"""tandem's exact-delay closed-loop step vs python-control with Pade approximations.

Same plant (seed-right, k=1.0646, h=0.084 s, T=0.056 s), same PI-sigma gains, a 2 s unit
reference step on a 1e-4 s grid. Measured in one run:

* tandem: criterion's mean time for `step_2s_digital_1e-4_recorded` (digital PI at 1e-4 s,
  delay exact, converged sub-steps, y and u recorded every 1e-4 s: what `tandem step
  --control-period 1e-4 --dt 1e-4` runs), run by this script;
* python-control 0.10.2: `feedback(C * P_pade_n)` + `step_response` for Pade orders 1-10,
  timed with timeit.

Accuracy reference: the continuous PI loop, tandem's converged fourth-order solution of the
delay-differential loop (`tandem step` without --control-period), recorded on the same grid.
Errors are max |y - y_ref| over the grid.

Usage: bench/peers/run.sh step_pade.py
"""
import json
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import control as ct
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TANDEM = ROOT / "target" / "release" / "tandem"
DURATION, DT = 2.0, 1e-4


def sh(*args):
    return subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def tandem_step(dt, path, digital=True):
    extra = ["--control-period", repr(dt)] if digital else []
    sh(str(TANDEM), "step", "--plant", "seed-right", "--methods", "sigma", "--duration", str(DURATION),
       "--dt", repr(dt), "--csv", str(path), *extra)
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data["t"], data["y_sigma"]


def on_grid(t, y, grid):
    return np.interp(grid, t, y)


def main():
    sh("cargo", "build", "--release", "-q", "-p", "tandem-cli")
    design = json.loads(sh(str(TANDEM), "tune", "--plant", "seed-right", "--method", "sigma", "--json"))
    kp, ki = design["designs"][0]["kp"], design["designs"][0]["ki"]
    k, h, T = 1.0646, 0.084, 0.056
    grid = np.linspace(0.0, DURATION, int(round(DURATION / DT)) + 1)

    with tempfile.TemporaryDirectory() as d:
        tb, yb = tandem_step(DT, Path(d) / "b.csv", digital=False)
        tt, yt = tandem_step(DT, Path(d) / "c.csv")
    y_ref = on_grid(tb, yb, grid)
    err_tandem = np.max(np.abs(on_grid(tt, yt, grid) - y_ref))

    print("running criterion for tandem (cargo bench -p tandem-plant --bench step) ...", file=sys.stderr)
    sh("cargo", "bench", "-q", "-p", "tandem-plant", "--bench", "step", "--", "--noplot", "step_2s_digital_1e-4_recorded")
    est = json.loads((ROOT / "target/criterion/step_2s_digital_1e-4_recorded/new/estimates.json").read_text())
    t_tandem = est["mean"]["point_estimate"] * 1e-9

    C = ct.tf([kp, ki], [1.0, 0.0])
    P0 = ct.tf([k], [T, 1.0])
    rows = []
    for n in range(1, 11):
        num, den = ct.pade(h, n)
        P = P0 * ct.tf(num, den)

        def run():
            return ct.step_response(ct.feedback(C * P, 1), T=grid).outputs

        y = np.asarray(run()).ravel()
        reps = 20
        t = min(timeit.repeat(run, number=reps, repeat=3)) / reps
        rows.append((n, t, np.max(np.abs(y - y_ref))))

    print(f"plant seed-right, PI-sigma Kp={kp:.6f} Ki={ki:.6f}; 2 s step on a {DT:g} s grid "
          f"({grid.size} samples)")
    print("reference: tandem's converged continuous-loop solution (RK4 + Hermite, exact delay)\n")
    print("| method | time per response | tandem speed-up | max abs error vs exact |")
    print("|---|---:|---:|---:|")
    print(f"| tandem, exact delay, digital PI at dt = 1e-4 s | {t_tandem * 1e6:.1f} us | 1.0x | {err_tandem:.2e} |")
    for n, t, e in rows:
        print(f"| python-control, Pade order {n} | {t * 1e3:.2f} ms | {t / t_tandem:.0f}x | {e:.2e} |")


if __name__ == "__main__":
    main()

"""tandem simulate vs a straightforward NumPy loop of the same formation cascade.

Both run tandem's built-in default scenario (read here from `tandem scenario` with tomllib):
two robots, the paper's sine path, PI-sigma wheel loops on the seed plants, 200 s at a 1 ms
step. The NumPy loop is written independently from the equations, the way a researcher would:

* PI-sigma gains from the closed form of the triple root (not from tandem);
* exact-delay ZOH wheel plants from the modified z-transform, delay h = m dt + theta:
  y+ = e^{-dt/T} y + k e^{-(dt-theta)/T}(1 - e^{-theta/T}) u[n-m-1]... (see `wheel`);
* the formation law q_ref' = J^+ (p_d' + K e) with J^+ = numpy.linalg.pinv(J) of the analytic
  Jacobian (a second route to tandem's closed-form inverse);
* inverse kinematics, wheel map, reference scaling, voltage scaling and conditional
  integration as documented in tandem-robot's cascade module;
* the unicycle advanced along the exact arc of the step-averaged wheel speeds.

It prints the time of each, the speed-up, and the largest difference between the two
trajectories (every recorded 10 ms row): the independent cross-check.

Usage: bench/peers/run.sh cascade_numpy.py [--duration 200]
"""
import argparse
import json
import math
import statistics
import subprocess
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TANDEM = ROOT / "target" / "release" / "tandem"


def sh(*args):
    return subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def pi_sigma(k, h, T):
    s0 = (-(4 * T + h) + math.sqrt(8 * T * T + h * h)) / (2 * h * T)
    e = math.exp(h * s0)
    kp = -e * (h * T * s0 * s0 + (h + 2 * T) * s0 + 1) / k
    ki = -(e * (T * s0 * s0 + s0) + k * kp * s0) / k
    return kp, ki


class Wheel:
    """FOPDT k e^{-hs}/(Ts+1) under a ZOH input at period dt, delay exact."""

    def __init__(self, k, h, T, dt, kp, ki, ts, vmax):
        m = math.floor(h / dt + 1e-9)
        theta = h - m * dt
        if theta < 1e-9 * dt:
            theta = 0.0
        a = math.exp(-dt / T)
        # Over [t_n, t_n+1): u[n-m-1] acts for theta, then u[n-m] for dt - theta.
        self.a = a
        self.b_new = k * (1 - math.exp(-(dt - theta) / T))
        self.b_old = k * (math.exp(-(dt - theta) / T) - a)
        self.hist = np.zeros(m + 2)  # hist[0] = u[n], hist[j] = u[n-j]
        self.m = m
        self.y = 0.0
        self.kp, self.ki_ts, self.i = kp, ki * ts, 0.0
        self.u = 0.0
        self.max_speed = abs(k) * vmax

    def step(self):
        self.hist = np.roll(self.hist, 1)
        self.hist[0] = self.u
        self.y = self.a * self.y + self.b_new * self.hist[self.m] + self.b_old * self.hist[self.m + 1]
        return self.y


def numpy_cascade(scn, duration):
    sim = scn["simulation"]
    dt = sim["step"]
    n = int(round(duration / dt))
    rec = int(round(scn["output"]["sample_period"] / dt))
    K = np.diag(scn["formation"]["gains"])
    D_d, B_d = scn["formation"]["distance"], scn["formation"]["bearing"]
    tr = scn["trajectory"]
    robots = []
    for r in scn["robots"]:
        vmax = r["voltage_limit"]
        wheels = []
        for key in ("right_wheel", "left_wheel"):
            p = r[key]
            kp, ki = pi_sigma(p["k"], p["h"], p["T"])
            wheels.append(Wheel(p["k"], p["h"], p["T"], dt, kp, ki, dt, vmax))
        a = r["point_offset"]
        x, y, phi = r["pose"]
        robots.append(dict(a=a, l=r["half_track"], r=r["wheel_radius"], vmax=vmax,
                           pose=np.array([x - a * math.cos(phi), y - a * math.sin(phi), phi]),
                           wheels=wheels))
    rows = []
    for step in range(n + 1):
        t = step * dt
        q = np.array([[rb["pose"][0] + rb["a"] * math.cos(rb["pose"][2]),
                       rb["pose"][1] + rb["a"] * math.sin(rb["pose"][2])] for rb in robots]).ravel()
        d = q[2:] - q[:2]
        D = np.hypot(d[0], d[1])
        p = np.array([(q[0] + q[2]) / 2, (q[1] + q[3]) / 2, D, math.atan2(d[1], d[0])])
        pd = np.array([tr["speed"] * t, tr["amplitude"] * math.sin(tr["omega"] * t), D_d, B_d])
        pd_dot = np.array([tr["speed"], tr["amplitude"] * tr["omega"] * math.cos(tr["omega"] * t), 0, 0])
        e = pd - p
        e[3] = (e[3] + math.pi) % (2 * math.pi) - math.pi
        if step % rec == 0:
            rows.append([t, *q])
        if step == n:
            break
        J = np.array([
            [0.5, 0, 0.5, 0],
            [0, 0.5, 0, 0.5],
            [-d[0] / D, -d[1] / D, d[0] / D, d[1] / D],
            [d[1] / D**2, -d[0] / D**2, -d[1] / D**2, d[0] / D**2],
        ])
        qd = np.linalg.pinv(J) @ (pd_dot + K @ e)
        for i, rb in enumerate(robots):
            phi = rb["pose"][2]
            R = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi) / rb["a"], math.cos(phi) / rb["a"]]])
            v, w = R @ qd[2 * i:2 * i + 2]
            ref = np.array([(v + rb["l"] * w) / rb["r"], (v - rb["l"] * w) / rb["r"]])
            f = max(abs(ref[0]) / rb["wheels"][0].max_speed, abs(ref[1]) / rb["wheels"][1].max_speed)
            if f > 1:
                ref = ref / f
            err = ref - np.array([wh.y for wh in rb["wheels"]])
            u = np.array([wh.kp * err[j] + wh.i for j, wh in enumerate(rb["wheels"])])
            m = np.max(np.abs(u))
            applied = u * (rb["vmax"] / m) if m > rb["vmax"] else u
            for j, wh in enumerate(rb["wheels"]):
                inc = wh.ki_ts * err[j]
                pushes = (u[j] > applied[j] and inc > 0) or (u[j] < applied[j] and inc < 0)
                if not pushes:
                    wh.i += inc
                wh.u = applied[j]
        for rb in robots:
            before = np.array([wh.y for wh in rb["wheels"]])
            after = np.array([wh.step() for wh in rb["wheels"]])
            wr, wl = (before + after) / 2
            v = rb["r"] * (wr + wl) / 2
            w = rb["r"] * (wr - wl) / (2 * rb["l"])
            x, y, phi = rb["pose"]
            dphi = w * dt
            if abs(dphi) > 1e-9:
                x += v / w * (math.sin(phi + dphi) - math.sin(phi))
                y -= v / w * (math.cos(phi + dphi) - math.cos(phi))
            else:
                x += v * dt * math.cos(phi + dphi / 2)
                y += v * dt * math.sin(phi + dphi / 2)
            rb["pose"] = np.array([x, y, phi + dphi])
    return np.array(rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=200.0)
    args = ap.parse_args()
    sh("cargo", "build", "--release", "-q", "-p", "tandem-cli")
    text = sh(str(TANDEM), "scenario")
    text = text.replace("duration = 200.0", f"duration = {args.duration}")
    scn = tomllib.loads(text)

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.toml"
        path.write_text(text)
        times = []
        for i in range(5):
            out = Path(d) / f"o{i}"
            sh(str(TANDEM), "simulate", str(path), "--out", str(out))
            times.append(json.loads((out / "summary.json").read_text())["compute_time_s"])
        ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    t_tandem = statistics.median(times)

    t0 = time.perf_counter()
    rows = numpy_cascade(scn, args.duration)
    t_numpy = time.perf_counter() - t0

    ours = np.column_stack([ts["t"], ts["x_1"], ts["y_1"], ts["x_2"], ts["y_2"]])
    n = min(len(ours), len(rows))
    diff = np.max(np.abs(ours[:n, 1:] - rows[:n, 1:]))
    print(f"scenario: built-in default, {args.duration} s at 1 ms, two robots, PI-sigma wheel loops")
    print(f"{'implementation':<40} {'time [s]':>10} {'ratio':>10}")
    print(f"{'tandem simulate (median of 5)':<40} {t_tandem:>10.4f} {1.0:>9.1f}x")
    print(f"{'NumPy loop (numpy ' + np.__version__ + ')':<40} {t_numpy:>10.3f} {t_numpy / t_tandem:>9.0f}x")
    print(f"cross-check: max |difference| of the two points' positions over {n} rows: {diff:.3e} m")


if __name__ == "__main__":
    main()

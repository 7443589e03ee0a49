#!/usr/bin/env python3
"""tandem.step against python-control's Padé step, in the same process, and the Python
layer's per-call overhead.

    target/py-venv/bin/python bench/python_step.py [--reps N] [--pade ORDER]

tandem.step runs what `tandem step --methods sigma` runs: the exact-delay reference step and
load step of the PI-sigma loop on seed-right, with metrics converged to 0.01 pp / 0.1 %.
python-control gets the same loop with e^{-hs} replaced by an order-ORDER Padé approximation
and computes only the reference step, on the same time grid. Overhead = wall time of
tandem.step minus the seconds spent inside the Rust library call (StepResult.native_time_s):
option parsing, the SIGINT guard, the GIL, the result object (its report and arrays are
converted when first read: the second figure adds reading `.responses`). The same run times
the machine's floor (a native busy-wait as long as the step, through the same boundary) and a
short call; the layer's own overhead is the step's minus the floor's. The three are timed in
alternating blocks of back-to-back calls. Build the wheel in release (`pip install
./crates/tandem-py`, or `maturin build --release`) and run it on an idle machine: on a loaded
one the figures measure the scheduler. On a VM they vary between runs by 2x to 4x with what
the neighbours do; bench/python_overhead_instructions.py counts the same overhead in
instructions, which does not.
"""

import argparse
import statistics
import time
import warnings

import control
import numpy as np

import tandem


def best_and_median(f, reps):
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--pade", type=int, default=5)
    a = ap.parse_args()

    p = tandem.Plant.builtin("seed-right")
    d = tandem.tune(p, "sigma").designs[0]
    r = tandem.step(p, "sigma")
    t = r.responses["sigma"].t
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tandem.PadeWarning)
        g = p.to_control(a.pade)
    cl = control.feedback(control.tf([d.kp, d.ki], [1.0, 0.0]) * g, 1)

    best_t, med_t = best_and_median(lambda: tandem.step(p, "sigma"), a.reps)
    best_c, med_c = best_and_median(lambda: control.step_response(cl, t), a.reps)
    _, y_pade = control.step_response(cl, t)
    err = float(np.max(np.abs(y_pade - r.responses["sigma"].y)))

    # Overhead, against the machine's floor: `_tandem._spin(s)` busy-waits s seconds
    # natively (GIL released) and returns, so it pays what any native call of that length
    # pays on this machine (on a VM, the first Python work after milliseconds of native work
    # runs from cold caches: tens of microseconds) and nothing of this layer's work. The
    # three are timed in alternating blocks of back-to-back calls, as a loop of calls runs
    # (the first call of each block, which follows another kind, is not counted).
    from tandem import _tandem

    over, floor, with_arrays = [], [], []
    native = r.native_time_s
    block = 10
    for _ in range(max(a.reps, 200) // block):
        for i in range(block + 1):
            t0 = time.perf_counter()
            s = tandem.step(p, "sigma", duration=0.5, dt=1e-3)
            if i:
                over.append(time.perf_counter() - t0 - s.native_time_s)
            native = s.native_time_s
        for i in range(block + 1):
            t0 = time.perf_counter()
            spun = _tandem._spin(native)
            if i:
                floor.append(time.perf_counter() - t0 - spun)
        # The arrays are built on first use of .responses: a call and that, timed together.
        for i in range(block + 1):
            t0 = time.perf_counter()
            s = tandem.step(p, "sigma", duration=0.5, dt=1e-3)
            s.responses["sigma"].y
            if i:
                with_arrays.append(time.perf_counter() - t0 - s.native_time_s)
    # The same call warm: a short response repeated (the layer's own work, caches warm).
    warm = []
    for _ in range(200):
        t0 = time.perf_counter()
        s = tandem.step(p, "manual", kp=0.2384, ki=2.6, duration=0.05, dt=1e-3)
        warm.append(time.perf_counter() - t0 - s.native_time_s)
    print(f"samples per response: {len(t)} (t up to {t[-1]:.3f} s)")
    print(f"tandem.step (exact delay, reference + load step, converged metrics): "
          f"best {best_t * 1e3:.3f} ms, median {med_t * 1e3:.3f} ms")
    print(f"python-control step_response (Padé order {a.pade}, reference step only): "
          f"best {best_c * 1e3:.3f} ms, median {med_c * 1e3:.3f} ms")
    print(f"ratio python-control / tandem (medians): {med_c / med_t:.2f}x")
    print(f"max |y_pade - y_exact|: {err:.3e} rad/s")
    # The machine's cold-cache inflation, measured on this layer's own Python post-processing
    # of a step (one frombuffer, six slices, a Response): warm, and after 5 ms asleep.
    from tandem import Response

    buf = np.zeros(3006).tobytes()

    def post():
        v = np.frombuffer(buf, dtype=np.float64)
        return Response("sigma", v[:501], v[501:1002], v[1002:1503], v[1503:2004],
                        v[2004:2505], v[2505:])

    def post_time(before):
        xs = []
        for _ in range(200):
            before()
            t0 = time.perf_counter()
            post()
            xs.append(time.perf_counter() - t0)
        return statistics.median(xs)

    post_warm = post_time(lambda: None)
    post_cold = post_time(lambda: time.sleep(0.005))
    mo, mf = statistics.median(over), statistics.median(floor)
    print(f"per-call overhead above the Rust call (500-sample step, {len(over)} calls): "
          f"median {mo * 1e6:.1f} us, min {min(over) * 1e6:.1f} us")
    print(f"the same with the arrays built (.responses read): median "
          f"{statistics.median(with_arrays) * 1e6:.1f} us, min {min(with_arrays) * 1e6:.1f} us")
    print(f"machine floor (a native busy-wait as long, same calls): median {mf * 1e6:.1f} us, "
          f"min {min(floor) * 1e6:.1f} us")
    print(f"this layer's own overhead (median overhead - median floor): {(mo - mf) * 1e6:.1f} us")
    print(f"the same Python post-processing warm: {post_warm * 1e6:.1f} us; after 5 ms asleep: "
          f"{post_cold * 1e6:.1f} us ({post_cold / post_warm:.0f}x: the machine's cold caches)")
    print(f"overhead of a short call (51 samples, manual design, {len(warm)} calls): "
          f"median {statistics.median(warm) * 1e6:.1f} us, min {min(warm) * 1e6:.1f} us")


if __name__ == "__main__":
    main()

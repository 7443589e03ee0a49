#!/usr/bin/env python3
"""The Python layer's per-call overhead as instructions (callgrind), which, unlike wall time,
does not depend on what else the machine's caches hold.

    target/py-venv/bin/python bench/python_overhead_instructions.py [--calls N]

For each workload below, the script runs itself under `valgrind --tool=callgrind` twice,
with 4 and 4 + N calls, and divides the difference by N (so imports, warm-up and the first
calls cancel out). Per call it reports, on the main thread:
  - total: instructions under Py_RunMain (the whole Python program);
  - native: instructions inside the Rust library call, i.e. under pyo3's `Python::detach`
    minus the GIL release and re-acquire (`SuspendAttach`), which belong to the layer;
  - overhead: total - native (option handling, the SIGINT guard, the GIL, building the
    result, the Python wrapper, freeing the previous result).
Workloads: `step` (tandem.step, PI-sigma on seed-right, 500 samples, as
bench/python_step.py times), `step+report` (and its report read, `to_dict()`),
`step+arrays` (and `.responses` read), `step+both` (both read: what the call built eagerly
before the results became lazy, so the figure to compare with an older build's), and
`reference` (`copy.deepcopy` of a dict of a step
report's shape, pure Python: to measure this machine's instruction rate on interpreter code).

Then it times the reference workload natively (no valgrind), warm and after a 5 ms spin,
and turns each overhead into microseconds at those two rates: the warm figure is what a
call costs when its code is in cache, the cold one what this machine's neighbours leave.
"""

import argparse
import copy
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

WORKLOADS = ("step", "step+report", "step+arrays", "step+both", "reference")


# The reference's input: a nested dict of a step report's shape (49 objects).
SAMPLE = {
    "schema": "tandem.step/1",
    "plant": {"name": "seed-right", "k": 1.0646, "h": 0.084, "T": 0.056},
    "responses": [{
        "method": "sigma", "kp": 0.2384, "ki": 4.2144,
        "step": {k: 0.1 * i for i, k in enumerate(
            ("rise", "settling", "band", "overshoot", "peak", "peak_t", "sse", "iae", "ise",
             "itae", "effort"))},
        "disturbance": {k: 0.2 * i for i, k in enumerate(
            ("peak", "peak_t", "recovery", "iae", "ise", "final"))},
        "numerics": {"controller": "continuous", "period": None, "duration": 0.5,
                     "step": {"n": 32, "h": 0.00175, "pp": 0.0, "rel": 2e-8, "ok": True},
                     "disturbance": {"n": 32, "h": 0.00175, "pp": 0.0, "rel": 5e-8,
                                     "ok": True}},
        "robust": None}],
    "skipped": [],
}


def reference():
    # Branchy interpreter work like the layer's (copy.deepcopy is pure Python).
    return copy.deepcopy(SAMPLE)


def run_workload(name, n):
    """The body run under valgrind: `n` calls of workload `name`."""
    if name == "reference":
        for _ in range(n):
            reference()
        return
    import tandem
    from tandem import _tandem

    p = tandem.Plant.builtin("seed-right")
    if name == "floor":
        for _ in range(n):
            _tandem._spin(0.0)
        return
    for _ in range(n):
        s = tandem.step(p, "sigma", duration=0.5, dt=1e-3)
        if name in ("step+report", "step+both"):
            s.to_dict()
        if name in ("step+arrays", "step+both"):
            s.responses["sigma"].y


def inclusive(out_file):
    """Function name -> inclusive instructions, from callgrind_annotate."""
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", out_file],
        capture_output=True, text=True, check=True).stdout
    d = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+(.*?)(?: \[[^\]]*\])?$", line)
        if not m:
            continue
        # "???:name" or "path/file.ext:name" (a Rust name has "::" but no "." before it); a
        # function listed under two file names (its inlined copies) is counted once, at its
        # largest.
        name = re.sub(r"^(\?\?\?|[^ :]*\.[A-Za-z]+):", "", m.group(2))
        d[name] = max(d.get(name, 0), int(m.group(1).replace(",", "")))
    return d


def measure(name, n, tmp):
    """Main-thread (total, native) instructions of `n` calls."""
    out = os.path.join(tmp, f"cg.{name}.{n}")
    # A fixed hash seed: with a random one, dict layouts (and the instructions of the
    # imports before the calls) differ between the two runs by up to a million.
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
         os.path.abspath(__file__), "--run", name, str(n)],
        check=True, capture_output=True, env={**os.environ, "PYTHONHASHSEED": "0"})
    d = inclusive(out)

    def get(pattern):
        return sum(v for k, v in d.items() if re.fullmatch(pattern, k))

    total = get(r"Py_RunMain")
    detach = get(r"pyo3::marker::Python::detach")
    if total == 0 or (name != "reference" and detach == 0):
        # A renamed or inlined symbol would make every instruction "overhead".
        sys.exit(f"{name}: Py_RunMain or pyo3's Python::detach not found in callgrind's "
                 "output (a build without symbols, or a pyo3 that inlines it?)")
    gil = get(r"pyo3::internal::state::SuspendAttach::new") + get(
        r"<pyo3::internal::state::SuspendAttach as core::ops::drop::Drop>::drop")
    return total, detach - gil


def rate(before, reps=400):
    """Median seconds of one reference() call, each after `before()`."""
    xs = []
    for _ in range(reps):
        before()
        t0 = time.perf_counter()
        reference()
        xs.append(time.perf_counter() - t0)
    return statistics.median(xs)


def spin(s):
    t = time.perf_counter()
    while time.perf_counter() - t < s:
        pass


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=40)
    ap.add_argument("--run", nargs=2, metavar=("WORKLOAD", "N"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.run:
        run_workload(a.run[0], int(a.run[1]))
        return
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        sys.exit("valgrind (callgrind) is needed: apt-get install valgrind")
    per = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in WORKLOADS:
            t0, n0 = measure(name, 4, tmp)
            t1, n1 = measure(name, 4 + a.calls, tmp)
            total, native = (t1 - t0) / a.calls, (n1 - n0) / a.calls
            if name != "reference" and not 0 < native < total:
                sys.exit(f"{name}: native {native:,.0f} of {total:,.0f} instructions per call: "
                         "the symbols were not counted right")
            per[name] = (total, native, total - native)
    warm_s = rate(lambda: None)
    cold_s = rate(lambda: spin(0.005))
    ref = per["reference"][0]
    warm_rate, cold_rate = ref / (warm_s * 1e9), ref / (cold_s * 1e9)
    print(f"instructions per call (main thread, mean of {a.calls} calls; callgrind):")
    # The microseconds are estimates: the overhead's instructions at the reference's rate.
    print(f"{'workload':<13} {'total':>12} {'native':>12} {'overhead':>10} "
          f"{'~warm us':>8} {'~cold us':>8}")
    for name in WORKLOADS:
        total, native, over = per[name]
        print(f"{name:<13} {total:12,.0f} {native:12,.0f} {over:10,.0f} "
              f"{over / warm_rate / 1e3:8.1f} {over / cold_rate / 1e3:8.1f}")
    print(f"this machine's rate on the reference (deepcopy of a 49-object dict, "
          f"{ref:,.0f} instructions): warm {warm_s * 1e6:.2f} us = {warm_rate:.2f} "
          f"instructions/ns; after a 5 ms spin {cold_s * 1e6:.2f} us = {cold_rate:.2f}/ns")


if __name__ == "__main__":
    main()

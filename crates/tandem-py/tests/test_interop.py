"""python-control and Matplotlib interoperability; results pickle; Ctrl-C."""

import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import tandem

control = pytest.importorskip("control")


def test_to_control_warns_and_matches_exact_step_closely():
    p = tandem.Plant.builtin("seed-right")
    d = tandem.tune(p, "sigma").designs[0]
    with pytest.warns(tandem.PadeWarning):
        g = p.to_control(8)
    c = control.tf([d.kp, d.ki], [1.0, 0.0])
    cl = control.feedback(c * g, 1)
    r = tandem.step(p, "sigma", duration=2.0, dt=1e-3).responses["sigma"]
    _, y = control.step_response(cl, r.t)
    # Order-8 Padé against the exact delay: close, not equal.
    err = np.max(np.abs(y - r.y))
    assert 1e-9 < err < 1e-2


def test_from_control_roundtrip():
    p = tandem.Plant(1.5, 0.07, 0.3)
    g = control.tf([3.0], [0.6, 2.0])  # 1.5 / (0.3 s + 1)
    q = tandem.Plant.from_control(g, delay=0.07)
    assert q == p
    assert tandem.Plant.from_control(control.tf2ss(g), 0.07).to_dict() == pytest.approx(p.to_dict())
    with pytest.raises(tandem.InvalidInput, match="first-order"):
        tandem.Plant.from_control(control.tf([1.0], [1.0, 2.0, 1.0]))
    assert tandem.Plant(1.0, 0.0, 0.2).to_control().dcgain() == pytest.approx(1.0)


def test_design_plot_and_region_plot():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    d = tandem.tune("seed-left", "simc").designs[0]
    ax = d.plot()
    assert len(ax.get_lines()) == 2
    ax = tandem.region("seed-left", sigma=[0.0, 5.0], points=32).plot()
    assert len(ax.get_lines()) >= 2


def test_results_pickle():
    r = tandem.tune("seed-right", "sigma")
    assert pickle.loads(pickle.dumps(r)) == r
    s = tandem.step("seed-right", "sigma", duration=0.5)
    s2 = pickle.loads(pickle.dumps(s))
    assert s2.to_dict() == s.to_dict()
    np.testing.assert_array_equal(s2.responses["sigma"].y, s.responses["sigma"].y)


def test_ctrl_c_interrupts_a_long_call():
    # 500000 s of the pair (rows every 100 s: little memory), interrupted after 1 s.
    code = (
        "import time, tandem\n"
        "print('ready', flush=True)\n"
        "t = time.perf_counter()\n"
        "try:\n"
        "    tandem.simulate(None, sets=['simulation.duration=500000', 'output.sample_period=100'])\n"
        "    print('finished')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', time.perf_counter() - t)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=120)
    assert out.startswith("interrupted"), out
    # The whole run takes over a minute in a release build (more in a debug one); interrupted
    # after 1 s, it stops within milliseconds.
    assert float(out.split()[1]) < 5.0, out


def test_ctrl_c_interrupts_a_monte_carlo_study_and_python_keeps_its_handler():
    # 4000 runs take about 2.5 minutes; the interrupt stops the runs under way within milliseconds.
    # Afterwards Python's own SIGINT handler is back: a second Ctrl-C raises at once.
    code = (
        "import signal, time, tandem\n"
        "h = signal.getsignal(signal.SIGINT)\n"
        "print('ready', flush=True)\n"
        "t = time.perf_counter()\n"
        "try:\n"
        "    tandem.monte_carlo(None, 4000, uncertainty='k=10%,h=20%,T=20%')\n"
        "    print('finished')\n"
        "except KeyboardInterrupt:\n"
        "    dt = time.perf_counter() - t\n"
        "    assert signal.getsignal(signal.SIGINT) is h\n"
        "    try:\n"
        "        signal.raise_signal(signal.SIGINT)\n"
        "        print('no second interrupt')\n"
        "    except KeyboardInterrupt:\n"
        "        print('interrupted', dt)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.5)
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert out.startswith("interrupted"), out
    # From the signal to the exception: a run under way stops within milliseconds; allow
    # for a loaded 2-core machine.
    assert time.perf_counter() - t0 < 5.0, out


def test_the_gil_is_released_during_a_call():
    import threading

    done = threading.Event()
    ticks = 0

    def work():
        tandem.simulate(None)
        done.set()

    th = threading.Thread(target=work)
    start = time.perf_counter()
    th.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    th.join()
    elapsed = time.perf_counter() - start
    # Holding the GIL, the call would leave this thread a tick or two; released, it ticks
    # throughout (at most one per millisecond).
    assert elapsed > 0.02 and ticks > 0.02 * elapsed / 0.001, (ticks, elapsed)


def test_spin_probe_takes_the_time_asked_and_responses_are_built_once():
    # The bench's machine floor: a native busy-wait of the asked length, GIL released.
    from tandem import _tandem

    t0 = time.perf_counter()
    spun = _tandem._spin(0.02)
    assert 0.02 <= spun <= time.perf_counter() - t0
    # StepResult builds its Responses on first use, once, as views of one buffer.
    s = tandem.step("seed-right", "sigma", duration=0.5)
    a = s.responses
    assert a is s.responses and a["sigma"].y.base is a["sigma"].t.base

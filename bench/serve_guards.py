#!/usr/bin/env python3
"""The figures behind `tandem serve`'s caps and the fuzzing campaign's requests replayed
(issue 17, README "A server on a shared machine"). Uses the release binary; every scene is
written to a temporary directory, nothing else is touched.

    cargo build --release -p tandem-cli
    python3 bench/serve_guards.py engine   # ns per robot-step, lattice and crossing scenes
    python3 bench/serve_guards.py server   # tune costs, caps, timeouts, connections, SIGTERM
"""
import json
import math
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "tandem")
TMP = tempfile.mkdtemp(prefix="serve_guards_")


def fleet(n, duration, cross=False):
    """n differential robots on a 0.7 m lattice, 1 ms steps; with `cross` each robot's slot
    is the next robot's start, so all of them cross the packed lattice (the filter works)."""
    side = math.ceil(math.sqrt(n))
    at = [(0.7 * (i % side), 0.7 * (i // side)) for i in range(n)]
    t = f"""[simulation]
duration = {duration}
step = 0.001
control_period = 0.001
inner_loop = "pi"

[output]
sample_period = {max(0.01, duration / 1000)}

[evaluation]
settling_time = {duration / 2}

[trajectory]
kind = "line"
start = [0.0, 0.0]
velocity = [0.1, 0.0]

[formation]
kind = "shape"
law = "slots"
orientation = 0.0
gains = 0.5

[safety]
enabled = true
margin = 0.05
gamma = 2.0
deadlock = "right_hand"
deadlock_gain = 0.5
"""
    for i, (x, y) in enumerate(at):
        ox, oy = at[(i + 1) % n] if cross else (x, y)
        t += f"""
[[robots]]
name = "r{i}"
pose = [{x}, {y}, 0.0]
offset = [{ox}, {oy}]
wheel_radius = 0.035
half_track = 0.1
point_offset = 0.1
voltage_limit = 12.0
radius = 0.13
right_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}
left_wheel  = {{ k = 1.1257, h = 0.0954, T = 0.0333 }}
"""
    return t


def compute_time(path):
    out = subprocess.run([BIN, "simulate", path, "--out", os.path.join(TMP, "out"), "--json"],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["compute_time_s"]


def engine():
    scenes = [(2, 2000, False), (20, 200, False), (100, 40, False), (1000, 0.2, False),
              (100, 5, True), (1000, 0.1, True)]
    for n, dur, cross in scenes:
        path = os.path.join(TMP, f"f{n}_{cross}.toml")
        open(path, "w").write(fleet(n, dur, cross))
        best = min(compute_time(path) for _ in range(3))
        steps = round(dur / 0.001)
        kind = "crossing" if cross else "on slots"
        print(f"{n:5d} robots {kind:9s} {dur:7g} s: {steps * n:.1e} robot-steps in {best:.3f} s, "
              f"{best / (steps * n) * 1e9:.0f} ns per robot-step")
    shuffle = os.path.join(ROOT, "scenarios", "shuffle20.toml")
    c = compute_time(shuffle)
    print(f"scenarios/shuffle20.toml: {c:.3f} s, {c / (120000 * 20) * 1e9:.0f} ns per robot-step")


def server():
    p = subprocess.Popen([BIN, "serve", "--port", "0"], stdout=subprocess.PIPE, text=True)
    host, port = re.search(r"http://([\d.]+):(\d+)", p.stdout.readline()).groups()
    port = int(port)

    def send(path, body, ctype):
        s = socket.create_connection((host, port))
        b = body.encode()
        s.sendall(f"POST {path} HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: {ctype}\r\n"
                  f"Content-Length: {len(b)}\r\nConnection: close\r\n\r\n".encode() + b)
        return s

    def req(path, body, ctype):
        s = send(path, body, ctype)
        data = b""
        while True:
            d = s.recv(65536)
            if not d:
                break
            data += d
        s.close()
        return data

    def status(r):
        return r.split(b" ")[1].decode()

    tune = lambda m: json.dumps({"plant": {"name": "seed-right"}, "methods": m})
    for methods in (["lambda"], ["sigma"], ["all"], ["fastest"]):
        ts = []
        for _ in range(7):
            t0 = time.perf_counter()
            r = req("/api/tune", tune(methods), "application/json")
            ts.append(time.perf_counter() - t0)
            assert status(r) == "200", r[:300]
        print(f"/api/tune {methods}: median {statistics.median(ts) * 1e3:.1f} ms of 7")
    big = fleet(2, 1e6)
    t0 = time.perf_counter()
    r = req("/api/simulate", big, "application/toml")
    print(f"pair, 10^9 steps ({len(big)} bytes): {status(r)} in {(time.perf_counter() - t0) * 1e3:.1f} ms")
    t0 = time.perf_counter()
    r = req("/api/simulate", fleet(1000, 1.0), "application/toml")
    print(f"1000 robots for 1 s: {status(r)} in {(time.perf_counter() - t0) * 1e3:.1f} ms")
    all16 = tune(["all"] * 16)
    t0 = time.perf_counter()
    r = req("/api/step", all16, "application/json")
    print(f"/api/step ['all'] x 16 ({len(all16)} bytes): {status(r)}, {len(r)} bytes in "
          f"{(time.perf_counter() - t0) * 1e3:.1f} ms")
    fds = lambda: len(os.listdir(f"/proc/{p.pid}/fd"))
    base = fds()
    conns = [socket.create_connection((host, port)) for _ in range(1000)]
    time.sleep(0.5)
    print(f"1000 idle connections: the server holds {fds()} descriptors ({base} with none)")
    t0 = time.perf_counter()
    r = req("/api/tune", tune(["sigma"]), "application/json")
    print(f"/api/tune after them: {status(r)} in {(time.perf_counter() - t0) * 1e3:.1f} ms; "
          f"the server then holds {fds()} descriptors")
    for c in conns:
        c.close()
    s = socket.create_connection((host, port))
    s.sendall(f"POST /api/tune HTTP/1.1\r\nHost: {host}\r\nContent-Le".encode())
    t0 = time.perf_counter()
    s.settimeout(60)
    s.recv(1)
    print(f"half-sent header: closed after {time.perf_counter() - t0:.2f} s")
    s = socket.create_connection((host, port))
    s.sendall(f"POST /api/tune HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
              f"Content-Length: 100\r\n\r\n{{".encode())
    t0 = time.perf_counter()
    s.settimeout(60)
    d = s.recv(4096)
    print(f"half-sent body: {status(d)} after {time.perf_counter() - t0:.2f} s")
    long = fleet(2, 100000)  # 2e8 robot-steps: at the cap
    held = [send("/api/simulate", long, "application/toml") for _ in range(2)]
    time.sleep(1.0)
    for c in held:
        c.close()
    t0 = time.perf_counter()
    r = req("/api/tune", tune(["sigma"]), "application/json")
    print(f"/api/tune after two 2e8-robot-step runs whose clients left: {status(r)} in "
          f"{(time.perf_counter() - t0) * 1e3:.1f} ms")
    t0 = time.perf_counter()
    r = req("/api/simulate", long, "application/toml")
    print(f"one 2e8-robot-step run, client waiting: {status(r)} after {time.perf_counter() - t0:.2f} s")
    inflight = send("/api/simulate", long, "application/toml")
    time.sleep(1.0)
    t0 = time.perf_counter()
    p.terminate()
    p.wait()
    print(f"SIGTERM with a run in flight: exit {p.returncode} after {(time.perf_counter() - t0) * 1e3:.0f} ms")
    inflight.close()


if __name__ == "__main__":
    {"engine": engine, "server": server}[sys.argv[1] if len(sys.argv) > 1 else "server"]()

#!/usr/bin/env python3
"""Scenario files for the fleet benchmarks (issue 16), written to a directory:

  ring_N.toml     N differential robots (the paper's build: 12 V PI-sigma wheels) holding a
                  ring of radius 0.2 N m on a 20 m circle, 200 s at 1 ms, safety filter on;
  shuffle_N.toml  N differential robots on a lattice of 0.7 m, each starting on another
                  robot's slot (a seeded derangement), 120 s at 1 ms, safety filter on.

Usage: bench/fleet_scenes.py OUT_DIR [N ...]   (default N: 10 20 50 100 200)
The 20-robot shuffle is scenarios/shuffle20.toml (the same generator, seed 16).
"""
import math
import os
import random
import sys

HEAD = """# Written by bench/fleet_scenes.py.
[simulation]
duration = {duration}
step = 0.001
control_period = 0.001
inner_loop = "pi"

[output]
sample_period = 0.01

[evaluation]
settling_time = {settling}

[trajectory]
{trajectory}

[formation]
kind = "shape"
law = "slots"
orientation = {orientation}
gains = 0.5

[safety]
enabled = true
margin = 0.05
gamma = 2.0
"""
ROBOT = """
[[robots]]
name = "{name}"
pose = [{x:.6f}, {y:.6f}, {phi:.6f}]
offset = [{ox:.6f}, {oy:.6f}]
wheel_radius = 0.035
half_track = 0.1
point_offset = 0.1
voltage_limit = 12.0
radius = 0.13
right_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}
left_wheel  = {{ k = 1.1257, h = 0.0954, T = 0.0333 }}
"""


def ring(n):
    rho = 0.2 * n
    s = HEAD.format(
        duration=200.0,
        settling=20.0,
        trajectory='kind = "circle"\ncenter = [0.0, 0.0]\nradius = 20.0\nomega = 0.005',
        orientation='"path"',
    )
    for i in range(n):
        a = 2 * math.pi * i / n
        ox, oy = rho * math.cos(a), rho * math.sin(a)
        # The path starts at (20, 0) heading north: the slot of offset o is (20 - oy, ox).
        s += ROBOT.format(name=f"r{i}", x=20.0 - oy + 0.05, y=ox, phi=math.pi / 2, ox=ox, oy=oy)
    return s


def shuffle(n, seed=16, cols=None):
    cols = cols or max(2, round(math.sqrt(n * 5 / 4)))
    rows = math.ceil(n / cols)
    rnd = random.Random(seed)
    pts = [(0.7 * c, 0.7 * r) for r in range(rows) for c in range(cols)][:n]
    order = list(range(n))
    rnd.shuffle(order)
    shift = max(1, n // 3 + 1)
    start = {order[k]: pts[order[(k + shift) % n]] for k in range(n)}
    s = HEAD.format(
        duration=120.0,
        settling=100.0,
        trajectory='kind = "line"\nstart = [0.0, 0.0]\nvelocity = [0.0, 0.0]',
        orientation="0.0",
    )
    for i in range(n):
        (sx, sy), (ox, oy) = start[i], pts[i]
        s += ROBOT.format(name=f"s{i + 1:03}", x=sx, y=sy, phi=rnd.uniform(-math.pi, math.pi), ox=ox, oy=oy)
    return s


def main():
    out = sys.argv[1]
    sizes = [int(a) for a in sys.argv[2:]] or [10, 20, 50, 100, 200]
    os.makedirs(out, exist_ok=True)
    for n in sizes:
        with open(os.path.join(out, f"ring_{n}.toml"), "w") as f:
            f.write(ring(n))
        with open(os.path.join(out, f"shuffle_{n}.toml"), "w") as f:
            f.write(shuffle(n))


if __name__ == "__main__":
    main()

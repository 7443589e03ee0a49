#!/usr/bin/env python3
"""The paper's Figs. 2, 5 and 6 from Python (run as a script; CI runs it).

    python crates/tandem-py/examples/paper_figures.py [OUT_DIR]

Fig. 2: σ-stability regions of the two wheel plants in the (Kp, Ki) plane, with the designs.
Fig. 5: unit reference-step responses of the five tuning rules, exact in the delay.
Fig. 6: the two-robot formation tracking x = 0.1 t, y = 0.5 sin(0.1 t) (the built-in
scenario), and its errors. Writes fig2.png, fig5.png, fig6.png to OUT_DIR (default
tandem-out/python).
"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import tandem  # noqa: E402


def main(out: pathlib.Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    plants = ("seed-right", "seed-left")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, name in zip(axes, plants):
        r = tandem.region(name)
        r.plot(ax)
        ax.set_title(f"Fig. 2: stability regions, {name} (σ* = {r.sigma_star:.3f} 1/s)")
    fig.tight_layout()
    fig.savefig(out / "fig2.png", dpi=110)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, name in zip(axes, plants):
        s = tandem.step(name, "all", duration=2.0)
        s.plot(ax)
        ax.set_title(f"Fig. 5: unit reference step, {name}")
    fig.tight_layout()
    fig.savefig(out / "fig5.png", dpi=110)

    run = tandem.simulate()
    ts = run.timeseries
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    a1.plot(ts["xc_d"], ts["yc_d"], "k--", label="desired centre")
    a1.plot(ts["xc"], ts["yc"], label="formation centre")
    a1.plot(ts["x_1"], ts["y_1"], alpha=0.6, label="robot 1")
    a1.plot(ts["x_2"], ts["y_2"], alpha=0.6, label="robot 2")
    a1.set_xlabel("x [m]")
    a1.set_ylabel("y [m]")
    a1.set_title("Fig. 6: trajectory tracking of a sine")
    a1.legend()
    a2.plot(ts["t"], ts["e_xc"], label="e_xC [m]")
    a2.plot(ts["t"], ts["e_yc"], label="e_yC [m]")
    a2.plot(ts["t"], ts["e_distance"], label="e_D [m]")
    a2.set_xlabel("t [s]")
    a2.set_title(f"errors; verdict {run.verdict}")
    a2.legend()
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig6.png", dpi=110)
    print(f"wrote {out / 'fig2.png'}, {out / 'fig5.png'}, {out / 'fig6.png'}; "
          f"formation verdict {run.verdict}, min distance {run.min_distance_m:.3f} m")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "tandem-out/python"))

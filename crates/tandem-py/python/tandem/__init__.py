"""tandem for Python: exact-delay PI design, identification and formation simulation.

Every function is a thin layer over the Rust library call the ``tandem`` CLI makes, with the
CLI's flags as keyword arguments (``-`` written ``_``) and the CLI's defaults. Each result's
``to_dict()`` equals what the matching ``tandem ... --json`` prints for the same input;
sampled signals are NumPy arrays. Units are SI and radians: k in (rad/s)/V, h and T in s,
Kp in V/(rad/s), Ki in V/rad, decay rates in 1/s.

    >>> import tandem
    >>> print(tandem.tune("seed-right"))          # doctest: +SKIP

Errors are :class:`InvalidInput` (bad plant, option, array or scenario) and
:class:`NotConverged` (an infeasible constraint, a record the model cannot fit), both
:class:`TandemError`, with the CLI's one-line message. Long calls release the GIL; Ctrl-C
stops tune, step, region and simulate within milliseconds.
"""

from __future__ import annotations

import copy
import itertools
import json
import os
import threading
import time
import warnings
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from . import _tandem
from ._tandem import InvalidInput, NotConverged, TandemError

__version__ = _tandem.__version__

__all__ = [
    "Plant",
    "Design",
    "TuneResult",
    "StepResult",
    "Response",
    "RegionResult",
    "Identification",
    "SimulationResult",
    "MonteCarloResult",
    "SweepResult",
    "identify",
    "tune",
    "analyse",
    "region",
    "step",
    "simulate",
    "monte_carlo",
    "sweep",
    "default_scenario",
    "TandemError",
    "InvalidInput",
    "NotConverged",
    "PadeWarning",
]


class PadeWarning(UserWarning):
    """A dead time replaced by a Padé approximation (python-control has no exact delay)."""


# --------------------------------------------------------------------------------- plants


# The built-in plants' names (a Plant of one of them is passed by name).
_BUILTIN = frozenset(("seed-right", "seed-left"))
_new = object.__new__


class Plant:
    """A FOPDT wheel plant ``G(s) = k e^{-h s} / (T s + 1)``.

    ``k`` [(rad/s)/V], finite and non-zero; ``h`` [s] >= 0; ``T`` [s], non-zero (T < 0: an
    unstable plant). Checked on construction (:class:`InvalidInput` otherwise).
    """

    __slots__ = ("k", "h", "T", "name")

    def __init__(self, k: float, h: float, T: float, name: str = "custom"):
        _, k, h, T = _tandem.plant({"k": k, "h": h, "T": T})
        self.k, self.h, self.T, self.name = k, h, T, name

    @classmethod
    def builtin(cls, name: str) -> "Plant":
        """A built-in plant: ``seed-right`` or ``seed-left`` (eq. (3) of the paper)."""
        name, k, h, T = _tandem.plant({"plant": name})
        p = cls.__new__(cls)
        p.k, p.h, p.T, p.name = k, h, T, name
        return p

    def to_dict(self) -> dict:
        """``{"k": .., "h": .., "T": ..}``."""
        return {"k": self.k, "h": self.h, "T": self.T}

    def _options(self) -> dict:
        if self.name in _BUILTIN:
            return {"plant": self.name}
        return {"k": self.k, "h": self.h, "T": self.T}

    def to_control(self, pade_order: int = 5):
        """A python-control ``TransferFunction`` with the delay replaced by a Padé
        approximation of order ``pade_order`` (warns :class:`PadeWarning`: it is approximate;
        tandem's own responses are exact in the delay)."""
        import control

        if not (isinstance(pade_order, int) and 0 <= pade_order <= 20):
            raise InvalidInput(f"pade_order must be an integer in 0..=20, got {pade_order!r}")
        g = control.tf([self.k], [self.T, 1.0])
        if self.h == 0.0:
            return g
        warnings.warn(
            f"e^(-{self.h} s) replaced by its order-{pade_order} Padé approximation: "
            "python-control's responses are approximate, tandem's are exact",
            PadeWarning,
            stacklevel=2,
        )
        num, den = control.pade(self.h, pade_order)
        return g * control.tf(num, den)

    @classmethod
    def from_control(cls, sys, delay: float = 0.0) -> "Plant":
        """The plant of a python-control first-order system ``b0 / (a1 s + a0)`` (a
        ``TransferFunction`` or a one-state ``StateSpace``) with dead time ``delay`` [s]."""
        import control

        if isinstance(sys, control.StateSpace):
            sys = control.ss2tf(sys)
        if not isinstance(sys, control.TransferFunction):
            raise InvalidInput(f"from_control needs a TransferFunction or StateSpace, got {type(sys).__name__}")
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise InvalidInput("from_control needs a single-input single-output system")
        num = np.trim_zeros(np.atleast_1d(np.asarray(sys.num[0][0], dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(sys.den[0][0], dtype=float)), "f")
        if len(num) != 1 or len(den) != 2 or den[1] == 0.0:
            raise InvalidInput(
                "from_control accepts first-order systems b0 / (a1 s + a0) with a0 != 0 "
                f"(got numerator {num.tolist()}, denominator {den.tolist()})"
            )
        return cls(num[0] / den[1], delay, den[0] / den[1])

    def __repr__(self) -> str:
        return f"Plant(k={self.k!r}, h={self.h!r}, T={self.T!r}, name={self.name!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Plant) and (self.k, self.h, self.T) == (other.k, other.h, other.T)

    def __reduce__(self):
        return (_plant_from_state, (self.k, self.h, self.T, self.name))


def _plant_from_state(k, h, T, name):
    p = Plant.__new__(Plant)
    p.k, p.h, p.T, p.name = k, h, T, name
    return p


def _plant_options(plant: Any) -> dict:
    """The CLI's ``--plant NAME``, ``--k K --h H --T T`` or ``--from FILE`` of ``plant``."""
    if isinstance(plant, Plant):
        return plant._options()
    if isinstance(plant, Identification):
        return plant.plant._options()
    if isinstance(plant, os.PathLike):
        return {"from": os.fspath(plant)}
    if isinstance(plant, str):
        if plant.endswith(".json") or os.path.isfile(plant):
            return {"from": plant}
        return {"plant": plant}
    if isinstance(plant, Mapping):
        return {"k": plant.get("k"), "h": plant.get("h"), "T": plant.get("T")}
    if isinstance(plant, (tuple, list)) and len(plant) == 3:
        k, h, T = plant
        return {"k": k, "h": h, "T": T}
    raise InvalidInput(
        "plant: give a name (seed-right, seed-left), a Plant, (k, h, T), "
        "{'k': .., 'h': .., 'T': ..}, an Identification or an identification JSON path"
    )


# -------------------------------------------------------------------------------- reports


_SCALARS = (str, int, float, bool, type(None))


def _copy_tree(x: Any) -> Any:
    """A deep copy of a JSON-shaped tree (dicts, lists, scalars), in a quarter of the time
    of ``copy.deepcopy``, which memoises and dispatches per object (7 against 29 us for a
    step report, warm); anything else is deep-copied the general way."""
    if type(x) is dict:
        return {k: v if type(v) in _SCALARS else _copy_tree(v) for k, v in x.items()}
    if type(x) is list:
        return [v if type(v) in _SCALARS else _copy_tree(v) for v in x]
    if type(x) in _SCALARS:
        return x
    return copy.deepcopy(x)


class Report:
    """A report: attribute access to its top-level keys, ``to_dict()`` as the CLI's JSON."""

    __slots__ = ("_data",)

    def __init__(self, data: dict):
        self._data = data

    def to_dict(self) -> dict:
        """The report as ``json.loads`` of the CLI's ``--json`` text (a deep copy)."""
        return _copy_tree(self._data)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no field {name!r}") from None

    def __getitem__(self, key: str):
        return self._data[key]

    def keys(self):
        """The report's top-level keys."""
        return self._data.keys()

    def __getstate__(self):
        return self._data

    def __setstate__(self, state):
        self._data = state

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and self._data == other._data

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(sorted(self._data))})"


def _num(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


class Design(Report):
    """One analysed PI design (an entry of the CLI's ``designs``): ``method``, ``kp``, ``ki``,
    ``decay_rate``, ``step``, ``disturbance``, ``margins``, ... on ``plant``."""

    __slots__ = ("plant",)

    def __init__(self, data: dict, plant: Plant):
        super().__init__(data)
        self.plant = plant

    def __getstate__(self):
        return (self._data, self.plant)

    def __setstate__(self, state):
        self._data, self.plant = state

    def response(self, **options) -> "StepResult":
        """This design's exact responses (``tandem.step`` with its gains as ``manual``); the
        field ``step`` holds its step metrics."""
        return step(self.plant, "manual", kp=self.kp, ki=self.ki, **options)

    def plot(self, ax=None, **options):
        """Plot the unit reference step and the load-disturbance response with Matplotlib;
        returns the axes."""
        r = self.response(**options).responses["manual"]
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.plot(r.t, r.y, label=f"{self.method}: reference step")
        ax.plot(r.t_d, r.yd, "--", label=f"{self.method}: load step")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("wheel speed [rad/s]")
        ax.set_title(f"{self.method}: Kp = {self.kp:.4g} V/(rad/s), Ki = {self.ki:.4g} V/rad")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax

    def __repr__(self) -> str:
        return f"Design(method={self.method!r}, kp={self.kp!r}, ki={self.ki!r})"


class TuneResult(Report):
    """``tandem tune --json``: ``plant``, ``designs``, ``skipped``, ``simulation``, ``checks``."""

    __slots__ = ()

    @property
    def plant(self) -> Plant:
        p = self._data["plant"]
        return _plant_from_state(p["k"], p["h"], p["T"], p["name"])

    @property
    def designs(self) -> list:
        plant = self.plant
        return [Design(d, plant) for d in self._data["designs"]]

    def __str__(self) -> str:
        p = self._data["plant"]
        lines = [
            f"plant {p['name']}: k = {p['k']:.6g} (rad/s)/V, h = {p['h']:.6g} s, T = {p['T']:.6g} s",
            f"{'method':<8} {'Kp':>9} {'Ki':>9} {'decay [1/s]':>11} {'overshoot [%]':>13} "
            f"{'settle [s]':>10} {'Ms':>6}",
        ]
        for d in self._data["designs"]:
            s = d.get("step") or {}
            lines.append(
                f"{d['method']:<8} {d['kp']:>9.4f} {d['ki']:>9.3f} {_num(d.get('decay_rate'), '11.3f'):>11} "
                f"{_num(s.get('overshoot_pct'), '13.2f'):>13} {_num(s.get('settling_time_s'), '10.4f'):>10} "
                f"{_num((d.get('margins') or {}).get('ms'), '6.3f'):>6}"
            )
        for s in self._data.get("skipped", []):
            lines.append(f"{s['method']}: skipped: {s['reason']}")
        return "\n".join(lines)


class Response:
    """One design's sampled exact responses: ``t``, ``y`` [rad/s], ``u`` [V] of the unit
    reference step and ``t_d``, ``yd``, ``ud`` of the unit load (input) step."""

    __slots__ = ("method", "t", "y", "u", "t_d", "yd", "ud")

    def __init__(self, method, t, y, u, t_d, yd, ud):
        self.method = method
        self.t, self.y, self.u, self.t_d, self.yd, self.ud = t, y, u, t_d, yd, ud

    def __repr__(self) -> str:
        return f"Response(method={self.method!r}, samples={len(self.t)})"


def _array(b: bytes) -> np.ndarray:
    # A read-only view of the bytes object: no copy.
    return np.frombuffer(b, dtype=np.float64)


# First reads of a StepResult's lazy parts (see StepResult.curves).
_LAZY_LOCK = threading.RLock()


class StepResult(Report):
    """``tandem step --json`` (``plant``, ``responses`` with each design's metrics,
    ``skipped``) plus :attr:`responses`: the sampled signals of each design as arrays."""

    __slots__ = ("_curves", "_native", "native_time_s")

    def __init__(self, data: Any, curves: Any = None, native_time_s: float = float("nan")):
        """``data``: the report (a dict, then ``curves`` is method -> :class:`Response`), or
        the extension's ``StepOutput``, whose report and responses are converted on first
        use (a call that reads only the metrics never builds the arrays; one that reads only
        the arrays never builds the dicts)."""
        if type(data) is _tandem.StepOutput:
            if curves is not None:
                raise TypeError("StepResult(StepOutput) takes no curves")
            self._native = data
        elif isinstance(data, dict):
            if not (curves is None or isinstance(curves, dict)):
                raise TypeError("StepResult(dict, curves): curves is method -> Response or None")
            super().__init__(data)
            self._native = None
            curves = {} if curves is None else curves
        else:
            raise TypeError(f"StepResult: a report dict or a StepOutput, got {type(data).__name__}")
        self._curves = curves
        #: Seconds spent in the Rust library call (the rest of the call is this layer).
        self.native_time_s = native_time_s

    def __getattr__(self, name: str):
        # `_data` is unset until the report is first read: convert it then, once (under the
        # lock, so that threads racing to it share one tree).
        if name == "_data":
            native = object.__getattribute__(self, "_native")
            if native is None:
                raise AttributeError(name)
            with _LAZY_LOCK:
                try:
                    return object.__getattribute__(self, "_data")
                except AttributeError:
                    self._data = native.report()
                    return self._data
        return super().__getattr__(name)

    def to_dict(self) -> dict:
        """The report as ``json.loads`` of the CLI's ``--json`` text (a new tree)."""
        try:
            data = object.__getattribute__(self, "_data")
        except AttributeError:
            # Not read yet: a fresh conversion is the copy.
            return self._native.report()
        return _copy_tree(data)

    @property
    def curves(self) -> dict:
        """Method name -> :class:`Response` (views of one float64 buffer per design)."""
        if self._curves is None:
            # Built once: a second thread reading .responses meanwhile waits here, then
            # finds them (reentrant, for a finalizer that reads another result's). The
            # native series are freed only once the arrays are in place, so an error or a
            # Ctrl-C in between loses nothing.
            with _LAZY_LOCK:
                if self._curves is None:
                    out = {}
                    for method, n, m, b in self._native.curves():
                        # One read-only view of the bytes, sliced: t, y, u (n samples), then
                        # t, yd, ud (m).
                        a = _array(b)
                        out[method] = Response(method, a[:n], a[n:2 * n], a[2 * n:3 * n],
                                               a[3 * n:3 * n + m], a[3 * n + m:3 * n + 2 * m],
                                               a[3 * n + 2 * m:])
                    self._curves = out
                    self._native.release_curves()
        return self._curves

    def __getstate__(self):
        return (self._data, self.curves, self.native_time_s)

    def __setstate__(self, state):
        self._data, self._curves, self.native_time_s = state
        self._native = None

    @property
    def responses(self) -> dict:
        """Method name -> :class:`Response`."""
        return self.curves

    def plot(self, ax=None, disturbance: bool = False):
        """Every design's reference-step (or load-step) response on one axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        for name, r in self.curves.items():
            if disturbance:
                ax.plot(r.t_d, r.yd, label=name)
            else:
                ax.plot(r.t, r.y, label=name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("wheel speed [rad/s]")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax


class RegionResult(Report):
    """``tandem region --json``: ``sigma_star``, ``levels`` (each ``sigma`` and its
    ``region`` with the ``polygon`` in the (Kp, Ki) plane), ``designs``."""

    __slots__ = ()

    def polygons(self) -> list:
        """``(sigma, array of shape (n, 2))`` per non-empty level."""
        out = []
        for lv in self._data["levels"]:
            if lv.get("region"):
                out.append((lv["sigma"], np.asarray(lv["region"]["polygon"], dtype=float)))
        return out

    def plot(self, ax=None):
        """The regions' boundaries and the designs' gains (the paper's Fig. 2)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        for sigma, poly in self.polygons():
            ax.plot(poly[:, 0], poly[:, 1], label=f"σ = {sigma:.3g} 1/s")
        for d in self._data.get("designs", []):
            ax.plot(d["kp"], d["ki"], "o")
            ax.annotate(str(d["method"]), (d["kp"], d["ki"]))
        ax.set_xlabel("Kp [V/(rad/s)]")
        ax.set_ylabel("Ki [V/rad]")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax


class Identification(Report):
    """``tandem identify --json``: ``plant`` (k, h, T), ``std_errors``, ``ci95``, ``fit_percent``,
    ``residuals``, ``pso``, ``search``, ... (and ``designs`` when ``tune=`` was given)."""

    __slots__ = ()

    @property
    def plant(self) -> Plant:
        p = self._data["plant"]
        return Plant(p["k"], p["h"], p["T"], name="identified")


class SimulationResult(Report):
    """``tandem simulate --json`` (the run's summary) plus :attr:`timeseries`: the columns of
    its ``timeseries.csv`` as arrays."""

    __slots__ = ("timeseries",)

    def __init__(self, data: dict, timeseries: dict):
        super().__init__(data)
        self.timeseries = timeseries

    def __getstate__(self):
        return (self._data, self.timeseries)

    def __setstate__(self, state):
        self._data, self.timeseries = state

    def to_dataframe(self):
        """The timeseries as a pandas DataFrame (pandas needed)."""
        import pandas as pd

        return pd.DataFrame(self.timeseries)


class MonteCarloResult(Report):
    """``monte_carlo.json`` of ``tandem simulate --monte-carlo``: ``runs``, ``seed``,
    ``pass_rate``, percentiles, ``per_run``."""

    __slots__ = ()


# ------------------------------------------------------------------------------ functions


def _strip_none(d: dict) -> dict:
    return {k: v for k, v in d.items() if v is not None}


def tune(plant: Any = "seed-right", method: str | Sequence[str] = "all", **options) -> TuneResult:
    """``tandem tune --json``: designs by each method, each analysed exactly.

    ``method``: sigma, lambda, haalman, simc, amigo, fastest, manual, all (or a list);
    options are the CLI's flags: ``lambda_``/``lambda``, ``tau_c``, ``kp``, ``ki``,
    ``max_overshoot`` [%], ``max_ms``, ``gain_tolerance`` [%], ``uncertainty`` (e.g.
    ``"k=10%,h=20%,T=20%"``), ``round_digits``, ``duration`` [s], ``dt`` [s],
    ``settling_band``, ``control_period`` [s].
    """
    o = _options(plant, options)
    o["method"] = _methods(method)
    return TuneResult(_tandem.tune(o))


def analyse(plant: Any, kp: float, ki: float, **options) -> Design:
    """The exact analysis of the PI ``kp`` [V/(rad/s)], ``ki`` [V/rad] on ``plant``
    (``tandem tune --method manual --kp KP --ki KI --json``'s one design)."""
    r = tune(plant, "manual", kp=kp, ki=ki, **options)
    return r.designs[0]


def region(plant: Any = "seed-right", sigma: Sequence[float] | float | None = None,
           methods: str | Sequence[str] = "all", points: int = 240, **options) -> RegionResult:
    """``tandem region --json``: σ-stability regions in the (Kp, Ki) plane (Fig. 2).

    ``sigma``: decay levels [1/s] >= 0 (default 0, 25, 50, 75 and 95 % of σ*); ``methods``:
    designs to mark (``"none"`` for none); ``points``: points per boundary arc (8..=100000).
    """
    o = _options(plant, options)
    if sigma is not None:
        o["sigma"] = [float(s) for s in np.atleast_1d(np.asarray(sigma, dtype=float))]
    o["methods"] = _methods(methods)
    o["points"] = points
    return RegionResult(_tandem.region(o))


def step(plant: Any = "seed-right", designs: Any = "all", t: Any = None, **options) -> StepResult:
    """``tandem step --json`` and each design's responses as arrays (Fig. 5).

    ``designs``: method names (a comma-separated string or a list), or a
    :class:`TuneResult` / list of :class:`Design` (their methods, re-designed exactly; a
    ``manual`` design keeps its gains). ``t``: the horizon [s] (a number), or a uniform grid
    starting at 0 (the samples are then on it), or None for the CLI's default.
    """
    if t is None and type(designs) is str and type(plant) is Plant and "lambda_" not in options:
        # The common call, without the general conversions below: the same options (the
        # extension ignores None values, as _strip_none does), in fewer steps, each of which
        # costs microseconds on the cold cache a long native call leaves.
        options["methods"] = designs
        if plant.name in _BUILTIN:
            options.setdefault("plant", plant.name)
        else:
            options.setdefault("k", plant.k)
            options.setdefault("h", plant.h)
            options.setdefault("T", plant.T)
        out, native_s = _tandem.step(options)
        r = _new(StepResult)
        r._native, r._curves, r.native_time_s = out, None, native_s
        return r
    o = _options(plant, options)
    o["methods"] = _design_methods(designs, o)
    grid = None
    if t is not None:
        ta = np.asarray(t, dtype=float)
        if ta.ndim == 0:
            o["duration"] = float(ta)
        else:
            grid = ta
            if ta.ndim != 1 or len(ta) < 2 or ta[0] != 0.0:
                raise InvalidInput("t: give a duration [s] or a uniform grid starting at 0 s")
            dt = np.diff(ta)
            if not (np.all(np.isfinite(ta)) and np.all(dt > 0) and np.ptp(dt) <= 1e-9 * dt.mean()):
                raise InvalidInput("t: the grid must be finite and uniformly increasing")
            o["duration"] = float(ta[-1])
            o["dt"] = float(ta[-1] / (len(ta) - 1))
    out, native_s = _tandem.step(o)
    r = StepResult(out, None, native_s)
    if grid is not None:
        for resp in r.curves.values():
            if len(resp.t) != len(grid) or np.max(np.abs(resp.t - grid)) > 1e-9 * grid[-1]:
                raise InvalidInput(
                    f"t: the responses were sampled at {len(resp.t)} points, not on the given grid of {len(grid)}"
                )
    return r


def identify(t: Any, u: Any = None, y: Any = None, *, time_col: str = "time",
             input_col: str = "input", output_col: str = "output", source: str | None = None,
             **options) -> Identification:
    """``tandem identify --json``: k, h, T of a FOPDT plant from a record (PSO + refinement).

    ``t``, ``u``, ``y``: 1-D arrays of equal length (time [s], input [V], output [rad/s]); or
    ``t`` a pandas DataFrame with columns ``time_col``, ``input_col``, ``output_col``.
    Options: ``swarm``, ``iterations``, ``seed``, ``bounds`` (e.g. ``"h=0:0.2"``),
    ``refine``, ``time_unit``, ``input_unit``, ``output_unit``, ``tune`` (methods to design
    on the identified plant) and the tuning flags for it.
    """
    if u is None and y is None and hasattr(t, "columns"):
        df = t
        for c in (time_col, input_col, output_col):
            if c not in df.columns:
                raise InvalidInput(f"no column '{c}' in the DataFrame; columns found: {', '.join(map(str, df.columns))}")
        t, u, y = df[time_col], df[input_col], df[output_col]
        source = source or "DataFrame"
    if u is None or y is None:
        raise InvalidInput("identify needs t, u and y (arrays of equal length) or a DataFrame")
    arrays = []
    for name, a in (("t", t), ("u", u), ("y", y)):
        try:
            x = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InvalidInput(f"{name}: not an array of numbers ({e})") from None
        if x.ndim != 1:
            raise InvalidInput(f"{name}: a 1-D array is needed, got shape {x.shape}")
        arrays.append(np.ascontiguousarray(x).tobytes())
    if "tune" in options and not isinstance(options["tune"], (str, type(None))):
        options["tune"] = _methods(options["tune"])
    return Identification(_tandem.identify(*arrays, source or "arrays", _strip_none(options)))


def default_scenario() -> str:
    """The built-in default scenario, TOML (what ``tandem scenario`` prints)."""
    return _tandem.default_scenario()


def _scenario(scenario: Any) -> tuple:
    if scenario is None:
        return ("default", "")
    if isinstance(scenario, os.PathLike):
        return ("path", os.fspath(scenario))
    if isinstance(scenario, Mapping):
        try:
            return ("json", json.dumps(scenario, allow_nan=False))
        except (TypeError, ValueError) as e:
            raise InvalidInput(f"scenario: a dict of TOML-representable values ({e})") from None
    if isinstance(scenario, str):
        if "\n" in scenario or "=" in scenario:
            return ("toml", scenario)
        return ("path", scenario)
    raise InvalidInput("scenario: give TOML text, a path or a dict")


def _sets(sets: Any) -> list:
    if sets is None:
        return []
    if isinstance(sets, Mapping):
        return [f"{k}={v}" for k, v in sets.items()]
    return [str(s) for s in sets]


def simulate(scenario: Any = None, sets: Any = None) -> SimulationResult:
    """``tandem simulate --json``: run a formation scenario (TOML text, a path, a dict, or
    None for the built-in default), with ``sets`` as the CLI's ``--set KEY=VALUE`` (a list
    of strings or a dict). The summary is the CLI's; :attr:`SimulationResult.timeseries` has
    the columns of ``timeseries.csv`` as arrays. Nothing is written to disk."""
    kind, payload = _scenario(scenario)
    report, header, cols = _tandem.simulate(kind, payload, _sets(sets))
    return SimulationResult(report, {h: _array(c) for h, c in zip(header, cols)})


def _mc_shard(kind, payload, sets, runs, seed, opts, start, end):
    return _tandem.monte_carlo_shard(kind, payload, sets, runs, seed, opts, start, end)


def _chunks(n: int, shards: int) -> list:
    shards = max(1, min(shards, n))
    bounds = [round(i * n / shards) for i in range(shards + 1)]
    return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]


def monte_carlo(scenario: Any = None, runs: int = 100, *, uncertainty: str, seed: int = 1,
                sets: Any = None, ident: str | os.PathLike | None = None, force: bool = False,
                executor: Any = None, shards: int | None = None) -> MonteCarloResult:
    """``monte_carlo.json`` of ``tandem simulate --monte-carlo RUNS --uncertainty U --seed S``:
    ``runs`` perturbed copies of the scenario, each wheel's plant drawn from ``uncertainty``
    (e.g. ``"k=10%,h=20%,T=20%"``, or ``cov``/``ci95`` with ``ident``, an identification
    JSON path).

    With ``executor`` (any ``concurrent.futures.Executor``, or a ``dask.distributed.Client``),
    the run indices are split in ``shards`` ranges (default: 4 per worker, at least 4) run as
    separate tasks; run ``i`` always draws from ``(seed, i)``, so the report is the same for
    any executor and shard count (except ``compute_time_s``, the wall time measured here).
    """
    kind, payload = _scenario(scenario)
    opts = _strip_none({"uncertainty": uncertainty, "from": os.fspath(ident) if ident else None,
                        "force": force})
    sets_ = _sets(sets)
    if executor is None:
        return MonteCarloResult(_tandem.monte_carlo(kind, payload, sets_, runs, seed, opts))
    if shards is None:
        shards = 4 * max(1, _workers(executor))
    if not (isinstance(runs, int) and runs > 0):
        # The library's message for the whole study.
        return MonteCarloResult(_tandem.monte_carlo(kind, payload, sets_, runs, seed, opts))
    start = time.perf_counter()
    futures = [executor.submit(_mc_shard, kind, payload, sets_, runs, seed, opts, a, b)
               for a, b in _chunks(runs, shards)]
    parts = [f.result() for f in futures]
    elapsed = time.perf_counter() - start
    return MonteCarloResult(_tandem.monte_carlo_assemble(
        kind, payload, sets_, runs, seed, opts, json.dumps(parts), elapsed))


def _workers(executor: Any) -> int:
    for attr in ("_max_workers",):
        n = getattr(executor, attr, None)
        if isinstance(n, int):
            return n
    info = getattr(executor, "scheduler_info", None)
    if callable(info):
        try:
            return max(1, len(info().get("workers", {})))
        except Exception:  # noqa: BLE001 - any failure: assume one worker
            return 1
    return 1


class SweepResult:
    """The points of a :func:`sweep` and ``fn``'s result at each, in grid order."""

    __slots__ = ("points", "results")

    def __init__(self, points: list, results: list):
        self.points, self.results = points, results

    def __iter__(self):
        return iter(zip(self.points, self.results))

    def __len__(self) -> int:
        return len(self.points)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SweepResult) and self.points == other.points and self.results == other.results

    def __repr__(self) -> str:
        return f"SweepResult({len(self.points)} points)"


def _grid_points(grid: Any) -> list:
    if isinstance(grid, Mapping):
        names = list(grid)
        values = [list(np.atleast_1d(grid[n]).tolist()) if not isinstance(grid[n], (list, tuple)) else list(grid[n])
                  for n in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*values)]
    return list(grid)


def _call(fn: Callable, point: Any):
    if isinstance(point, Mapping):
        return fn(**point)
    return fn(point)


def _run_chunk(fn: Callable, points: list) -> list:
    return [_call(fn, p) for p in points]


def sweep(fn: Callable, grid: Any, executor: Any = None, shards: int | None = None) -> SweepResult:
    """``fn`` at every point of ``grid``: a dict of name -> values (the Cartesian product,
    each point passed as keyword arguments) or an iterable of points (dicts as keywords,
    anything else as the one argument).

    With ``executor`` (a ``concurrent.futures.Executor`` or a ``dask.distributed.Client``),
    the points are split in ``shards`` contiguous chunks (default: 4 per worker), each one
    task; ``fn`` must then be picklable (a module-level function). tandem's functions are
    deterministic (identification is seeded), so the results are the same for any executor
    and shard count, and always in grid order.
    """
    points = _grid_points(grid)
    if executor is None or not points:
        return SweepResult(points, [_call(fn, p) for p in points])
    if shards is None:
        shards = 4 * max(1, _workers(executor))
    futures = [executor.submit(_run_chunk, fn, points[a:b]) for a, b in _chunks(len(points), shards)]
    results = []
    for f in futures:
        results.extend(f.result())
    return SweepResult(points, results)


# -------------------------------------------------------------------------------- helpers


def _methods(m: Any) -> str:
    if isinstance(m, str):
        return m
    if isinstance(m, Iterable):
        return ",".join(str(x) for x in m)
    raise InvalidInput(f"methods: a name or a list of names, got {type(m).__name__}")


def _design_methods(designs: Any, o: dict) -> str:
    if isinstance(designs, TuneResult):
        designs = designs.designs
    if isinstance(designs, Design):
        designs = [designs]
    if isinstance(designs, (list, tuple)) and designs and all(isinstance(d, Design) for d in designs):
        names = []
        for d in designs:
            if d.method == "manual":
                o["kp"], o["ki"] = d.kp, d.ki
            names.append(str(d.method))
        return ",".join(names)
    return _methods(designs)


def _options(plant: Any, options: dict) -> dict:
    o = _plant_options(plant)
    if "lambda_" in options:
        options["lambda"] = options.pop("lambda_")
    o.update(options)
    return _strip_none(o)

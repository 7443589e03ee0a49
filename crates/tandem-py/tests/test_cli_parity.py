"""Every function against the CLI's --json output for the same input."""

import json
import pickle

import numpy as np
import pytest

import tandem
from conftest import strip_timing


def test_tune_all_methods_equals_cli(cli):
    r = tandem.tune("seed-right")
    assert r.to_dict() == cli.json("tune", "--plant", "seed-right")
    assert [d.method for d in r.designs] == ["sigma", "lambda", "haalman", "simc", "amigo"]
    assert "sigma" in str(r) and "Kp" in str(r)


def test_tune_with_rule_flags_equals_cli(cli):
    r = tandem.tune((1.2, 0.05, 0.3), ["sigma", "lambda", "simc"], lambda_=0.2, tau_c=0.04,
                    max_ms=1.6, round_digits=3, settling_band=0.05)
    assert r.to_dict() == cli.json("tune", "--k", 1.2, "--h", 0.05, "--T", 0.3,
                                   "--method", "sigma,lambda,simc", "--lambda", 0.2,
                                   "--tau-c", 0.04, "--max-ms", 1.6, "--round-digits", 3,
                                   "--settling-band", 0.05)


def test_analyse_equals_cli_manual_design(cli):
    d = tandem.analyse("seed-left", 0.2, 3.0)
    want = cli.json("tune", "--plant", "seed-left", "--method", "manual", "--kp", 0.2, "--ki", 3.0)
    assert d.to_dict() == want["designs"][0]
    assert d.method == "manual" and d.kp == 0.2 and d.ki == 3.0


def test_region_equals_cli(cli):
    r = tandem.region("seed-right", sigma=[0.0, 5.0, 10.0], points=64)
    assert r.to_dict() == cli.json("region", "--plant", "seed-right", "--sigma", "0,5,10",
                                   "--points", 64)
    polys = r.polygons()
    assert polys and all(p.shape[1] == 2 for _, p in polys)


def test_region_default_levels_equals_cli(cli):
    assert tandem.region("seed-left", methods="none").to_dict() == cli.json(
        "region", "--plant", "seed-left", "--methods", "none")


def test_step_metrics_and_arrays_equal_cli(cli, tmp_path):
    r = tandem.step("seed-right", "sigma,simc", duration=1.0, dt=1e-3)
    csv = tmp_path / "r.csv"
    want = cli.json("step", "--plant", "seed-right", "--methods", "sigma,simc",
                    "--duration", 1.0, "--dt", 1e-3, "--csv", csv)
    assert r.to_dict() == want
    data = np.genfromtxt(csv, delimiter=",", names=True)
    for m in ("sigma", "simc"):
        resp = r.responses[m]
        assert len(resp.t) == len(data["t"]) == 1001
        np.testing.assert_allclose(resp.t, data["t"], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(resp.y, data[f"y_{m}"], rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(resp.u, data[f"u_{m}"], rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(resp.yd, data[f"yd_{m}"], rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(resp.ud, data[f"ud_{m}"], rtol=1e-8, atol=1e-12)


def test_step_on_a_given_grid(cli):
    t = np.linspace(0.0, 2.0, 401)
    r = tandem.step("seed-left", ["sigma"], t=t)
    np.testing.assert_allclose(r.responses["sigma"].t, t, rtol=0, atol=1e-12)
    assert r.to_dict() == cli.json("step", "--plant", "seed-left", "--methods", "sigma",
                                   "--duration", 2.0, "--dt", 2.0 / 400)


def test_step_of_tuned_designs(cli):
    designs = tandem.tune("seed-right", "sigma,amigo").designs
    r = tandem.step("seed-right", designs)
    assert set(r.responses) == {"sigma", "amigo"}
    assert r.to_dict() == cli.json("step", "--plant", "seed-right", "--methods", "sigma,amigo")


def _synth(cli, tmp_path, *args):
    path = tmp_path / "rec.csv"
    cli.run("synth", *args, "--out", path)
    return path


def test_identify_equals_cli(cli, tmp_path):
    path = _synth(cli, tmp_path, "--plant", "seed-left", "--noise", 0.01, "--seed", 4)
    data = np.genfromtxt(path, delimiter=",", names=True)
    id_ = tandem.identify(data["time"], data["input"], data["output"], source=str(path),
                          iterations=40, seed=3)
    want = cli.json("identify", path, "--iterations", 40, "--seed", 3)
    assert strip_timing(id_.to_dict()) == strip_timing(want)


def test_identify_dataframe_with_tune_equals_cli(cli, tmp_path):
    pd = pytest.importorskip("pandas")
    path = _synth(cli, tmp_path, "--plant", "seed-right", "--noise", 0.02, "--seed", 9)
    df = pd.read_csv(path)
    id_ = tandem.identify(df, source=str(path), tune="sigma,simc")
    want = cli.json("identify", path, "--tune", "sigma,simc")
    assert strip_timing(id_.to_dict()) == strip_timing(want)
    assert [d["method"] for d in id_.designs] == ["sigma", "simc"]


def test_simulate_equals_cli_summary_and_timeseries(cli, tmp_path):
    out = tmp_path / "out"
    sets = ["simulation.duration=12"]
    r = tandem.simulate(None, sets=sets)
    want = cli.json("simulate", "--set", sets[0], "--out", out)
    assert strip_timing(r.to_dict()) == strip_timing(want)
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert list(r.timeseries) == list(data.dtype.names)
    for name in data.dtype.names:
        np.testing.assert_array_equal(r.timeseries[name], data[name], err_msg=name)


def test_simulate_from_a_path_a_toml_string_and_a_dict(cli, tmp_path):
    import tomllib

    text = tandem.default_scenario().replace("duration = 200.0 ", "duration = 12.0 ", 1)
    assert "duration = 12.0 " in text
    path = tmp_path / "s.toml"
    path.write_text(text)
    want = strip_timing(cli.json("simulate", path, "--out", tmp_path / "o"))
    from_path = strip_timing(tandem.simulate(path).to_dict())
    assert from_path == want
    for other in (tandem.simulate(text), tandem.simulate(tomllib.loads(text))):
        d = strip_timing(other.to_dict())
        assert d.pop("scenario") != want["scenario"]
        assert d == {k: v for k, v in want.items() if k != "scenario"}


def test_monte_carlo_equals_cli(cli, tmp_path):
    out = tmp_path / "mc"
    cli.run("simulate", "--set", "simulation.duration=12", "--monte-carlo", 6, "--uncertainty",
            "k=10%,h=20%,T=20%", "--seed", 5, "--out", out)
    want = json.loads((out / "monte_carlo.json").read_text())
    r = tandem.monte_carlo(None, 6, uncertainty="k=10%,h=20%,T=20%", seed=5,
                           sets={"simulation.duration": 12})
    assert strip_timing(r.to_dict()) == strip_timing(want)
    assert r.runs == 6 and len(r.per_run) == 6


def test_step_results_convert_lazily_in_either_order(cli):
    # The report and the arrays are held natively until first read; whichever is read
    # first, both equal the CLI's, and a result pickled before either is read equals too.
    want = cli.json("step", "--plant", "seed-left", "--methods", "sigma,lambda", "--duration", 0.6, "--dt", 1e-3)
    a = tandem.step("seed-left", "sigma,lambda", duration=0.6, dt=1e-3)
    b = tandem.step("seed-left", "sigma,lambda", duration=0.6, dt=1e-3)
    c = pickle.loads(pickle.dumps(tandem.step("seed-left", "sigma,lambda", duration=0.6, dt=1e-3)))
    ya = a.responses["lambda"].y.copy()
    assert a.to_dict() == want
    assert b.plant["name"] == "seed-left" and b.to_dict() == want
    assert c.to_dict() == want
    for r in (b, c):
        np.testing.assert_array_equal(r.responses["lambda"].y, ya)
        np.testing.assert_array_equal(r.responses["sigma"].t, a.responses["sigma"].t)
    assert a == b == c
    # Once the arrays are built, the native series are freed; the arrays stay.
    assert a._native.curves() == [] and b._native.curves() == []
    assert a.to_dict() == want and set(a.responses) == {"sigma", "lambda"}
    # to_dict() copies the report as read (what == and pickling see), not a fresh one.
    a.plant["k"] = 2.0
    assert a.to_dict()["plant"]["k"] == 2.0 and a != b
    assert pickle.loads(pickle.dumps(a)).to_dict() == a.to_dict()
    # Only a report dict (with Responses or None) or the extension's result.
    with pytest.raises(TypeError):
        tandem.StepResult([("sigma", 1, 1, b"")])
    with pytest.raises(TypeError):
        tandem.StepResult(want, [("sigma", 1, 1, b"")])
    assert tandem.StepResult(want).responses == {} and tandem.StepResult(want).to_dict() == want
    assert len(a.responses["sigma"].t) == len(a.responses["sigma"].y) == 601


def test_to_dict_is_a_deep_copy():
    r = tandem.step("seed-right", "sigma", duration=0.3, dt=1e-3)
    d = r.to_dict()
    d["responses"][0]["step"]["overshoot_pct"] = -1.0
    d["plant"]["k"] = 0.0
    d["skipped"].append("x")
    assert r.to_dict() == tandem.step("seed-right", "sigma", duration=0.3, dt=1e-3).to_dict()
    assert r["plant"]["k"] == 1.0646 and r["skipped"] == []
    # Values that are not JSON-shaped are deep-copied too.
    tree = {"a": [1, {"b": np.arange(3.0)}]}
    c = tandem._copy_tree(tree)
    c["a"][1]["b"][0] = 9.0
    assert tree["a"][1]["b"][0] == 0.0 and c == {"a": [1, {"b": c["a"][1]["b"]}]}


def test_responses_read_from_threads_at_once_are_all_complete():
    # The arrays are moved out of the native result on first use; threads that race to it
    # all get them (none sees an empty dict).
    import sys
    import threading

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter can
    try:
        _race_responses(threading)
    finally:
        sys.setswitchinterval(interval)


def _race_responses(threading):
    for _ in range(20):
        r = tandem.step("seed-right", "sigma,simc", duration=0.3, dt=1e-3)
        seen, start = [], threading.Barrier(4)

        def read():
            start.wait()
            seen.append(sorted(r.responses))

        ts = [threading.Thread(target=read) for _ in range(4)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        assert seen == [["sigma", "simc"]] * 4


def test_step_fast_path_equals_the_general_path_and_the_cli(cli):
    # tandem.step(Plant, "names") takes a shorter route to the extension than other forms
    # of the same call (a list of names, a plant by name): all give the CLI's report.
    custom = tandem.Plant(1.2, 0.05, 0.3)
    for plant, flags in ((tandem.Plant.builtin("seed-left"), ["--plant", "seed-left"]),
                         (custom, ["--k", 1.2, "--h", 0.05, "--T", 0.3])):
        want = cli.json("step", *flags, "--methods", "sigma,simc", "--duration", 0.8,
                        "--dt", 1e-3)
        fast = tandem.step(plant, "sigma,simc", duration=0.8, dt=1e-3, round_digits=None)
        general = tandem.step(plant, ["sigma", "simc"], duration=0.8, dt=1e-3)
        assert fast.to_dict() == general.to_dict() == want
        np.testing.assert_array_equal(fast.responses["simc"].y, general.responses["simc"].y)
    # Options still override the plant's, and bad ones are refused the same way.
    r = tandem.step(custom, "sigma", duration=0.3, dt=1e-3, k=2.4)
    assert r.plant["k"] == 2.4
    with pytest.raises(tandem.InvalidInput, match="unknown option 'kpp'"):
        tandem.step(custom, "sigma", kpp=1.0)


def test_alternating_plants_each_get_their_own_design(cli):
    # The extension keeps the last plant's context (its region and PI-sigma design): calls
    # that alternate plants, or repeat one, must give each plant's own report.
    a, b = tandem.Plant.builtin("seed-right"), tandem.Plant(1.0646, 0.0841, 0.056)
    want_a = cli.json("step", "--plant", "seed-right", "--methods", "sigma", "--duration", 0.4,
                      "--dt", 1e-3)
    want_b = cli.json("step", "--k", 1.0646, "--h", 0.0841, "--T", 0.056, "--methods", "sigma",
                      "--duration", 0.4, "--dt", 1e-3)
    assert want_a["responses"][0]["kp"] != want_b["responses"][0]["kp"]
    for p, want in ((a, want_a), (b, want_b), (a, want_a), (a, want_a), (b, want_b)):
        assert tandem.step(p, "sigma", duration=0.4, dt=1e-3).to_dict() == want

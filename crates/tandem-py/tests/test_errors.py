"""Bad input raises a clear exception with the CLI's one-line message; never a crash."""

import numpy as np
import pytest

import tandem


def test_negative_dead_time_is_the_cli_message(cli):
    with pytest.raises(tandem.InvalidInput) as e:
        tandem.tune((1.0, -0.1, 0.2))
    assert str(e.value) == cli.error("tune", "--k", 1.0, "--h", -0.1, "--T", 0.2)
    assert "h" in str(e.value)
    with pytest.raises(tandem.InvalidInput):
        tandem.Plant(1.0, -0.1, 0.2)


def test_unknown_plant_and_bad_flags_are_the_cli_messages(cli):
    cases = [
        (lambda: tandem.tune("seed-middle"), ("tune", "--plant", "seed-middle")),
        (lambda: tandem.tune("seed-right", max_overshoot=float("nan")),
         ("tune", "--plant", "seed-right", "--max-overshoot", "NaN")),
        (lambda: tandem.tune("seed-right", "nope"), ("tune", "--plant", "seed-right", "--method", "nope")),
        (lambda: tandem.step("seed-right", "sigma", dt=-1.0),
         ("step", "--plant", "seed-right", "--methods", "sigma", "--dt", "-1")),
        (lambda: tandem.region("seed-right", sigma=[-1.0]), ("region", "--plant", "seed-right", "--sigma", "-1")),
        (lambda: tandem.region("seed-right", points=3), ("region", "--plant", "seed-right", "--points", "3")),
    ]
    for call, args in cases:
        with pytest.raises(tandem.InvalidInput) as e:
            call()
        assert str(e.value) == cli.error(*args)


def test_infeasible_constraint_is_not_converged_with_the_cli_message(cli):
    with pytest.raises(tandem.NotConverged) as e:
        tandem.tune("seed-right", "fastest", max_ms=1.01)
    assert str(e.value) == cli.error("tune", "--plant", "seed-right", "--method", "fastest",
                                     "--max-ms", "1.01")


def test_unknown_option_names_the_accepted_ones():
    with pytest.raises(tandem.InvalidInput, match="unknown option 'kpp'.*kp"):
        tandem.tune("seed-right", kpp=1.0)
    with pytest.raises(tandem.InvalidInput, match="option duration must be a number"):
        tandem.tune("seed-right", duration="long")
    # The first unknown in the caller's order, whatever the known ones around it.
    with pytest.raises(tandem.InvalidInput, match="unknown option 'zeta'"):
        tandem.step("seed-right", "sigma", duration=0.2, zeta=1, dt=1e-3, alpha=2)
    # Straight to the extension: a key that is not a string, a None unknown.
    from tandem import _tandem
    with pytest.raises(tandem.InvalidInput, match="option names must be strings, got 7"):
        _tandem.step({"plant": "seed-right", 7: 1.0})
    # None is no option, at either layer (an unknown name with None is no error).
    with pytest.raises(tandem.InvalidInput, match="unknown option 'bogus'"):
        _tandem.step({"plant": "seed-right", "methods": "sigma", "bogus": 1})
    a = _tandem.step({"plant": "seed-right", "methods": "sigma", "bogus": None, "dt": None})
    b = tandem.step("seed-right", "sigma", bogus=None, dt=None)
    assert a[0].report() == b.to_dict()


def _record(n=200):
    t = np.arange(n) * 0.01
    u = (t >= 0.2).astype(float)
    y = np.convolve(u, np.ones(5) / 5, mode="same")
    return t, u, y


def test_nan_in_arrays():
    t, u, y = _record()
    y[17] = np.nan
    with pytest.raises(tandem.InvalidInput, match=r"line 18, column 'output': 'NaN' is not a finite number"):
        tandem.identify(t, u, y)


def test_mismatched_lengths():
    t, u, y = _record()
    with pytest.raises(tandem.InvalidInput, match=r"different lengths \(200, 199, 200\)"):
        tandem.identify(t, u[:-1], y)


def test_not_one_dimensional_or_not_numbers():
    t, u, y = _record()
    with pytest.raises(tandem.InvalidInput, match="1-D"):
        tandem.identify(t.reshape(20, 10), u, y)
    with pytest.raises(tandem.InvalidInput, match="not an array of numbers"):
        tandem.identify(["a"] * 200, u, y)


def test_time_not_increasing():
    t, u, y = _record()
    t[50] = t[49]
    with pytest.raises(tandem.InvalidInput, match="does not increase"):
        tandem.identify(t, u, y)


def test_scenario_errors():
    with pytest.raises(tandem.InvalidInput, match="cannot read"):
        tandem.simulate("/nonexistent/scenario.toml")
    with pytest.raises(tandem.InvalidInput):
        tandem.simulate("[simulation]\nduration = -1\n")
    with pytest.raises(tandem.InvalidInput, match="TOML-representable"):
        tandem.simulate({"simulation": {"duration": float("nan")}})
    with pytest.raises(tandem.InvalidInput, match="needs --uncertainty"):
        tandem.monte_carlo(None, 2, uncertainty=None)


def test_errors_are_tandem_errors():
    assert issubclass(tandem.InvalidInput, tandem.TandemError)
    assert issubclass(tandem.NotConverged, tandem.TandemError)
    assert issubclass(tandem.TandemError, Exception)

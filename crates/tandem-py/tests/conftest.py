"""Shared fixtures: the CLI to compare with, and report comparison without timings."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]

# Wall-clock fields: the only ones that differ between two runs of the same input.
TIMING_KEYS = {"compute_time_s", "sink_time_s", "time_s", "global_time_s", "full_refine_time_s"}


def strip_timing(v):
    """``v`` without its wall-clock fields, at every level."""
    if isinstance(v, dict):
        return {k: strip_timing(x) for k, x in v.items() if k not in TIMING_KEYS}
    if isinstance(v, list):
        return [strip_timing(x) for x in v]
    return v


class Cli:
    """The ``tandem`` binary (``TANDEM_CLI``, or target/debug/tandem of the workspace)."""

    def __init__(self, path):
        self.path = path

    def run(self, *args, check=True, cwd=None):
        p = subprocess.run([self.path, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                           timeout=600)
        if check and p.returncode != 0:
            raise AssertionError(f"tandem {' '.join(map(str, args))} failed: {p.stderr}")
        return p

    def json(self, *args, cwd=None):
        return json.loads(self.run(*args, "--json", cwd=cwd).stdout)

    def error(self, *args):
        """The one-line message of a failing command (after ``error: ``)."""
        p = self.run(*args, check=False)
        assert p.returncode == 2, p.stderr
        line = p.stderr.strip().splitlines()[-1]
        assert line.startswith("error: "), line
        return line[len("error: "):]


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("TANDEM_CLI") or str(ROOT / "target" / "debug" / "tandem")
    if not os.access(path, os.X_OK):
        pytest.fail(f"the tandem CLI is needed for the comparisons: {path} (cargo build -p tandem-cli, or set TANDEM_CLI)")
    return Cli(path)

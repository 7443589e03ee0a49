#!/usr/bin/env python3
"""Fail when a crate that only runs at build time (a proc macro, a build script's dependency)
is missing from the opt-level 0 lists of Cargo.toml's release and dev profiles.

`[profile.X.package."*"]` takes precedence over `build-override`, so each such crate must be
named; one left out compiles at opt-level 1 or 2 and costs seconds of every clean build
(syn took 20 s at level 2 instead of 4 s at level 0). Reads `cargo metadata` (offline, from
Cargo.lock) for every workspace member and its dev- and build-dependencies.
"""
import json
import subprocess
import sys
import tomllib
from pathlib import Path

root = Path(__file__).resolve().parent.parent
meta = json.loads(subprocess.check_output(
    ["cargo", "metadata", "--format-version", "1", "--locked",
     "--filter-platform", "x86_64-unknown-linux-gnu"], cwd=root, text=True))
pkgs = {p["id"]: p for p in meta["packages"]}
nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}


def proc_macro(i):
    return any("proc-macro" in t["kind"] for t in pkgs[i]["targets"])


def kinds(dep):
    return {k["kind"] for k in dep["dep_kinds"]}


# Crates compiled for the target: members and what they link (normal and dev edges).
target, todo = set(), list(meta["workspace_members"])
while todo:
    x = todo.pop()
    if x in target:
        continue
    target.add(x)
    for d in nodes[x]["deps"]:
        if kinds(d) & {None, "dev"} and not proc_macro(d["pkg"]):
            todo.append(d["pkg"])
# Crates compiled for the host: proc macros, build dependencies and what they link.
host, todo = set(), []
for x in target:
    for d in nodes[x]["deps"]:
        if proc_macro(d["pkg"]) or "build" in kinds(d):
            todo.append(d["pkg"])
while todo:
    x = todo.pop()
    if x in host:
        continue
    host.add(x)
    todo += [d["pkg"] for d in nodes[x]["deps"] if kinds(d) & {None, "build"}]
build_only = sorted({pkgs[i]["name"] for i in host - target})

profiles = tomllib.loads((root / "Cargo.toml").read_text())["profile"]
bad = []
for prof in ("release", "dev"):
    table = profiles.get(prof, {}).get("package", {})
    for name in build_only:
        if table.get(name, {}).get("opt-level") != 0:
            bad.append(f'[profile.{prof}.package.{name}] opt-level = 0')
if bad:
    print("Cargo.toml: these build-time-only crates are not at opt-level 0:", file=sys.stderr)
    print("\n".join(bad), file=sys.stderr)
    sys.exit(1)
print(f"build profile: {len(build_only)} build-time-only crates at opt-level 0 in release and dev")

#!/usr/bin/env python3
"""Fail when a crate that only runs at build time (a proc macro, a build script's dependency)
is missing from the opt-level 0 lists of the release and dev profiles, or when tandem-py's
profiles (its own workspace) differ from the root's.

`[profile.X.package."*"]` takes precedence over `build-override`, so each such crate must be
named; one left out compiles at opt-level 1 or 2 and costs seconds of every clean build
(syn took 20 s at level 2 instead of 4 s at level 0). Reads `cargo metadata` (offline, from
Cargo.lock) for every workspace member and its dev- and build-dependencies.
"""
import functools
import json
import subprocess
import sys
import tomllib
from pathlib import Path

root = Path(__file__).resolve().parent.parent
# The root workspace, and tandem-py's own (it shares the root's target directory in CI, so
# the crates both compile are built once only when their profiles agree).
MANIFESTS = [root / "Cargo.toml", root / "crates" / "tandem-py" / "Cargo.toml"]


@functools.cache
def metadata(manifest):
    return json.loads(subprocess.check_output(
        ["cargo", "metadata", "--format-version", "1", "--locked",
         "--filter-platform", "x86_64-unknown-linux-gnu", "--manifest-path", str(manifest)],
        cwd=root, text=True))


def graph_names(manifest):
    """Names of every crate in `manifest`'s resolved graph."""
    return {p["name"] for p in metadata(manifest)["packages"]}


def build_only_crates(manifest):
    """Names of the crates that only run at build time in `manifest`'s workspace."""
    meta = metadata(manifest)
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
    # By name, as profiles select: a crate whose other version links into the target stays out.
    return sorted({pkgs[i]["name"] for i in host} - {pkgs[i]["name"] for i in target})


bad = []
profiles = {}
for manifest in MANIFESTS:
    rel = manifest.relative_to(root)
    profiles[rel] = tomllib.loads(manifest.read_text()).get("profile", {})
    build_only = build_only_crates(manifest)
    for prof in ("release", "dev"):
        table = profiles[rel].get(prof, {}).get("package", {})
        for name in build_only:
            if table.get(name, {}).get("opt-level") != 0:
                bad.append(f'{rel}: [profile.{prof}.package.{name}] opt-level = 0 is missing')
    print(f"{rel}: {len(build_only)} build-time-only crates")
# Every crate of tandem-py's graph gets the settings it gets in the root workspace. The root's
# tandem crates are members there (the profile's own level applies) and path dependencies in
# tandem-py (`package."*"` would apply), so each needs its own entry in tandem-py.
DEFAULT_LEVEL = {"dev": 0, "release": 3}
root_members = {p["name"] for p in metadata(MANIFESTS[0])["packages"]
                if p["id"] in metadata(MANIFESTS[0])["workspace_members"]}


def effective(profile, name, member):
    """The settings (opt-level, codegen-units) a crate gets from one profile."""
    pkg = profile.get("package", {})
    own = pkg.get(name, {})
    star = {} if member else pkg.get("*", {})
    return {key: own.get(key, star.get(key, profile.get(key)))
            for key in ("opt-level", "codegen-units")}


base, py = profiles[MANIFESTS[0].relative_to(root)], profiles[MANIFESTS[1].relative_to(root)]
for prof in ("release", "dev"):
    b = dict(base.get(prof, {}))
    b.setdefault("opt-level", DEFAULT_LEVEL[prof])
    p = dict(py.get(prof, {}))
    p.setdefault("opt-level", DEFAULT_LEVEL[prof])
    for key in ("lto", "debug", "panic"):
        if b.get(key) != p.get(key):
            bad.append(f"crates/tandem-py/Cargo.toml: [profile.{prof}] {key} = {b.get(key)!r} "
                       "as in Cargo.toml")
    for name in sorted(graph_names(MANIFESTS[1]) & graph_names(MANIFESTS[0])):
        want = effective(b, name, name in root_members)
        got = effective(p, name, False)
        if want != got:
            bad.append(f"crates/tandem-py/Cargo.toml: [profile.{prof}.package.{name}] must give "
                       f"{want} as the root does (gives {got})")
if bad:
    print("build profiles disagree:", file=sys.stderr)
    print("\n".join(bad), file=sys.stderr)
    sys.exit(1)
print("build profile: build-time-only crates at opt-level 0 in release and dev; "
      "tandem-py's profiles hold the root's")

#!/usr/bin/env bash
# Run a peer benchmark in its own venv: bench/peers/run.sh step_pade.py
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --upgrade pip
fi
"$venv/bin/pip" install -q -r "$here/requirements.txt"
cd "$root"
exec "$venv/bin/python" "$here/${1:-step_pade.py}" "${@:2}"

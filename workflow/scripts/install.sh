#!/usr/bin/env bash
# The pinned install: a venv at $1 (Python $2), then requirements.lock with uv and the project editable.
# uv (its version from the lock) is bootstrapped into the venv with pip where it is missing; it installs the
# lock several times faster than pip (benchmarks/install_speed.py). uv reads none of pip's settings, so the
# find-links a machine gives pip (PIP_FIND_LINKS, pip.conf) are passed on: a wheel pip would take from a local
# folder (a CPU build of torch, say) is the one uv takes, not a different build from the index.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv="$1"
python="${2:-python3.11}"
lock="requirements.lock"
uv_pin="$(grep -m1 '^uv==' "$lock")" || { echo "$lock: no 'uv==' pin (the installer's version)" >&2; exit 1; }

[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
[ -x "$venv/bin/uv" ] || "$venv/bin/pip" install -q "$uv_pin"

find_links=()
for dir in ${PIP_FIND_LINKS:-} $("$venv/bin/pip" config get global.find-links 2>/dev/null || true); do
  find_links+=(--find-links "$dir")
done
# the lock (resolved, so a lock missing a dependency fails here), then the project without its deps.
# --compile-bytecode: uv, unlike pip, writes no .pyc, and where PYTHONDONTWRITEBYTECODE is set nothing ever does,
# so every stage (and snakemake, dvc, the MLflow writer) would compile ~800 modules from source as it starts
# (benchmarks/install_speed.py --imports: the time to import the stack, without and with)
"$venv/bin/uv" pip install -q --compile-bytecode --python "$venv/bin/python" "${find_links[@]}" -r "$lock"
"$venv/bin/uv" pip install -q --python "$venv/bin/python" --no-deps -e .

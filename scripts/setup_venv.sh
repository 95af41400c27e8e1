#!/usr/bin/env bash
# Creates .venv in the repository root (if missing) and installs scripts/requirements.txt into it.
# Idempotent: pip runs only when the requirements (or the Python) changed since the last install.
# Prints the venv's python path on stdout (everything else goes to stderr), so:
#     PY=$(scripts/setup_venv.sh) && "$PY" scripts/compare_embree.py --help
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
requirements="$repo/scripts/requirements.txt"
stamp="$venv/.requirements.stamp"
python="$venv/bin/python"

say() { echo "setup_venv: $*" >&2; }

venv_works() { [ -x "$python" ] && "$python" -m pip --version >/dev/null 2>&1; }

if ! venv_works; then
    rm -rf "$venv"
    say "creating $venv"
    if ! python3 -m venv "$venv" >&2; then
        # Debian and Ubuntu ship venv's ensurepip in a separate package.
        rm -rf "$venv"
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
            say "python3 -m venv failed: installing python3-venv"
            export DEBIAN_FRONTEND=noninteractive
            apt-get update -qq >&2
            apt-get install -y -qq python3-venv >&2
            python3 -m venv "$venv" >&2
        else
            say "python3 -m venv failed: install python3-venv (e.g. sudo apt-get install python3-venv) and rerun"
            exit 1
        fi
    fi
fi

want="$( { sha256sum "$requirements"; "$python" --version; } 2>&1 | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    say "installing $(basename "$requirements")"
    "$python" -m pip install --quiet --disable-pip-version-check -r "$requirements" >&2
    echo "$want" >"$stamp"
else
    say "requirements unchanged: nothing to install"
fi
echo "$python"

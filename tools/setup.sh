#!/usr/bin/env bash
# Set up everything snakegait needs on a fresh Debian 12 machine, idempotently:
#   1. Debian packages: minisign (signature interop tests), gcc, and where the kernel has no
#      AF_CAN, user-mode-linux + kmod (real vcan inside UML for the CAN tests);
#   2. the virtual environment .venv holding exactly the lock requirements/workstation.txt
#      (torch's CPU build and the checkers included) and the project, editable; brought back to
#      the lock whenever pyproject.toml or the lock changes (`make lock` refreshes the lock).
# Environment: PYTHON (default python3.11, else python3), VENV (default .venv).
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\n==> %s\n' "$*"; }

if [ -z "${PYTHON:-}" ]; then
    if command -v python3.11 >/dev/null; then PYTHON=python3.11; else PYTHON=python3; fi
fi
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    echo "setup: snakegait needs Python 3.11; $PYTHON is $("$PYTHON" --version 2>&1)." >&2
    echo "       Set PYTHON=/path/to/python3.11." >&2
    exit 2
fi
VENV=${VENV:-.venv}

# --- 1. Debian packages ------------------------------------------------------------------------
missing=()
command -v minisign >/dev/null || missing+=(minisign)
command -v gcc >/dev/null || missing+=(gcc)
command -v ip >/dev/null || missing+=(iproute2)
if ! "$PYTHON" -c 'import socket; socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)' \
        2>/dev/null; then
    # No CAN in this kernel: the vcan tests run inside User-Mode Linux.
    [ -x /usr/bin/linux.uml ] || missing+=(user-mode-linux)
    command -v insmod >/dev/null || [ -x /usr/sbin/insmod ] || missing+=(kmod)
fi
if [ ${#missing[@]} -gt 0 ]; then
    say "installing Debian packages: ${missing[*]}"
    if [ "$(id -u)" -eq 0 ]; then SUDO=(); elif command -v sudo >/dev/null; then SUDO=(sudo);
    else
        echo "setup: need root to install ${missing[*]} (apt-get install ${missing[*]})" >&2
        exit 2
    fi
    "${SUDO[@]}" apt-get update -q
    DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y -q --no-install-recommends \
        "${missing[@]}"
fi

# --- 2. virtual environment: exactly the lock ------------------------------------------------------
# requirements/workstation.txt (`make lock` writes it) pins every distribution with its hashes,
# torch's CPU build, pip, setuptools and the checkers among them: whatever newer releases the
# index holds, this installs the same set, and anything else found in the venv is removed.
LOCK=requirements/workstation.txt
want="$(cat pyproject.toml "$LOCK" | sha256sum | cut -d' ' -f1)"
stamp="$VENV/.snakegait-installed"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$VENV/bin/snakegait-studio" ]; then
    echo "setup: $VENV is up to date (the lock, $LOCK)"
    exit 0
fi
say "creating $VENV and installing the lock $LOCK (a few minutes on a fresh machine)"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
# pip itself first, as locked: the venv's own pip (23.2 with Python 3.11.7) installs the rest
# ~15 % slower than the locked one (measured).
awk '/^[^ #]/ { keep = ($0 ~ /^pip==/) } keep' "$LOCK" > "$VENV/pip-lock.txt"
"$VENV/bin/python" -m pip install -q --require-hashes --no-deps -r "$VENV/pip-lock.txt"
# --no-deps: the lock is the whole set; --require-hashes: each file is the one that was locked.
"$VENV/bin/python" -m pip install -q --require-hashes --no-deps -r "$LOCK"
# The project itself, built with the locked setuptools (no isolated build fetching the newest).
"$VENV/bin/python" -m pip install -q --no-deps --no-build-isolation -e .
read -r -a extra <<< "$("$VENV/bin/python" tools/lockcheck.py --extras "$LOCK")"
if [ ${#extra[@]} -gt 0 ]; then
    say "removing what the lock does not hold: ${extra[*]}"
    "$VENV/bin/python" -m pip uninstall -q -y "${extra[@]}"
fi
"$VENV/bin/python" tools/lockcheck.py --installed "$LOCK"
echo "$want" > "$stamp"
echo "setup: $VENV ready ($("$VENV/bin/snakegait-studio" --version), exactly $LOCK)"

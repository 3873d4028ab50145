#!/usr/bin/env bash
# Refresh the committed lock files from pyproject.toml, on purpose (`make lock`):
#   requirements/workstation.txt  snakegait[studio,cluster,dev]: the studio, Ray, the checkers,
#                                 torch's CPU build
#   requirements/robot.txt        snakegait: the robot install (no simulator, no learning library)
# Both carry sha256 hashes of every file (pip installs them with --require-hashes), and the build
# requirements (setuptools, wheel) too, so that `pip install --no-build-isolation` builds the
# project from the lock instead of whatever the index serves that day.  pip-tools resolves with
# pip's own resolver and configuration, so the lock holds what `pip install` picks on this kind of
# machine: torch==2.13.0+cpu is the CPU build (see README, "Installs").
# Then: commit the two files; tools/setup.sh installs exactly them, and
# tests/test_lock.py fails while pyproject.toml and the lock disagree.
# Environment: LOCK_TOOL (default .venv/bin/pip-compile).
set -euo pipefail
cd "$(dirname "$0")/.."
LOCK_TOOL=${LOCK_TOOL:-.venv/bin/pip-compile}
if [ ! -x "$LOCK_TOOL" ]; then
    echo "lock: $LOCK_TOOL not found; run tools/setup.sh first (pip-tools is in the dev extra)" >&2
    exit 2
fi
export CUSTOM_COMPILE_COMMAND="make lock"
common=(--quiet --generate-hashes --allow-unsafe --strip-extras --all-build-deps --upgrade
        --no-emit-index-url --no-emit-find-links --no-emit-trusted-host)
echo "lock: resolving the robot install (.)"
"$LOCK_TOOL" "${common[@]}" -o requirements/robot.txt pyproject.toml
echo "lock: resolving the workstation install (.[studio,cluster,dev]); a minute or two"
"$LOCK_TOOL" "${common[@]}" --extra studio --extra cluster --extra dev \
    -o requirements/workstation.txt pyproject.toml
.venv/bin/python tools/lockcheck.py --write-stamp
echo "lock: requirements/robot.txt and requirements/workstation.txt written; run tools/setup.sh"

#!/usr/bin/env bash
# The robot install, proved: a clean venv with only the robot lock (requirements/robot.txt: the
# base dependencies, hashed) and `pip install .`, plus the workstation lock's pytest, running the
# shared and onboard tests against the installed wheel (not the source tree).
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOT_VENV=.venv-robot
PYTHON=${PYTHON:-$(command -v python3.11 || command -v python3)}
rm -rf "$ROBOT_VENV" build/lib build/bdist*
"$PYTHON" -m venv "$ROBOT_VENV"
"$ROBOT_VENV/bin/python" -m pip install -q --require-hashes --no-deps -r requirements/robot.txt
"$ROBOT_VENV/bin/python" -m pip install -q --no-deps --no-build-isolation .
# The test runner as the workstation lock pins it, hashes and all (and nothing it does not lock).
runner="$ROBOT_VENV/test-runner.txt"
awk '/^[^ #]/ { keep = ($0 ~ /^(pytest|pytest-timeout|pluggy|iniconfig|pygments)==/) } keep' \
    requirements/workstation.txt > "$runner"
"$ROBOT_VENV/bin/python" -m pip install -q --require-hashes --no-deps -r "$runner"
"$ROBOT_VENV/bin/python" -m pip check
echo "robot venv holds: $("$ROBOT_VENV/bin/pip" list --format=freeze | tr '\n' ' ')"
# The pytest script (not `python -m pytest`) keeps the source tree off sys.path.
SNAKEGAIT_ROBOT_VENV=1 "$ROBOT_VENV/bin/pytest" -m "not vcan" --color=no -p no:cacheprovider \
    tests/shared tests/onboard

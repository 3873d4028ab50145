#!/usr/bin/env bash
# The whole test suite, as CI runs it (`make test` calls this; `.ci/run` calls `make test`):
#   set-up, lint + format, mypy strict, import-linter contracts, the pytest suite, the vcan tests
#   on real SocketCAN (natively or inside User-Mode Linux), and the onboard + shared tests again
#   in a clean robot venv made with plain `pip install .` (no extras).
# Every step runs even after a failure; the exit status is non-zero if any step failed.
set -uo pipefail
cd "$(dirname "$0")/.."

tools/setup.sh || exit $?
V=.venv/bin
failed=()
step() {
    local name=$1
    shift
    printf '\n==> %s\n' "$name"
    local start=$SECONDS
    if "$@"; then
        printf -- '--> %s: ok (%ss)\n' "$name" $((SECONDS - start))
    else
        printf -- '--> %s: FAILED (%ss)\n' "$name" $((SECONDS - start))
        failed+=("$name")
    fi
}

step "ruff lint" "$V/ruff" check .
step "ruff format" "$V/ruff" format --check .
step "mypy strict (shared, onboard, firmware_sim, studio)" "$V/mypy"
step "import-linter contracts" "$V/lint-imports"
step "pytest (all but vcan)" "$V/pytest" -m "not vcan" --color=no
step "pytest vcan (real SocketCAN)" .venv/bin/python tools/vcan/run.py --timeout 1200 -- \
    "$PWD/$V/pytest" -m vcan --color=no -p no:cacheprovider
step "robot venv: pip install . (no extras), onboard + shared tests" tools/test_robot_venv.sh

printf '\n'
if [ ${#failed[@]} -gt 0 ]; then
    printf 'FAILED steps: %s\n' "${failed[*]}"
    exit 1
fi
echo "all steps passed"

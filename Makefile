# snakegait — the README's two commands are `make demo` and `make test`.
.PHONY: demo test setup lock lint test-vcan test-robot-venv schema vectors dbc clean

# Set up (Debian packages, .venv) and run the main job.
# DEMO_OUT=DIR picks the output folder (default: a new snakegait-demo-* folder here).
demo: setup
	.venv/bin/snakegait-studio demo $(if $(DEMO_OUT),--out $(DEMO_OUT),)

# The whole suite, as CI runs it (.ci/run calls exactly this).
test:
	tools/test.sh

setup:
	tools/setup.sh

# Re-resolve requirements/*.txt from pyproject.toml, on purpose (commit the result).
lock: setup
	tools/lock.sh

lint: setup
	.venv/bin/ruff check . && .venv/bin/ruff format --check . && .venv/bin/mypy && .venv/bin/lint-imports

# Only the tests that need real SocketCAN, natively or inside User-Mode Linux.
test-vcan: setup
	.venv/bin/python tools/vcan/run.py -- $(CURDIR)/.venv/bin/pytest -m vcan --color=no -p no:cacheprovider

test-robot-venv:
	tools/test_robot_venv.sh

# Regenerate committed artefacts (tests fail when they are stale).
schema: setup
	.venv/bin/python -m shared.gaitfile --write
vectors:
	python3 tools/gen_mit_vectors.py
dbc: setup
	.venv/bin/python -m shared.dbc eels > shared/actuator.dbc
	.venv/bin/python -m shared.dbc --sensors eels > shared/sensors.dbc

clean:
	rm -rf .venv .venv-robot build .pytest_cache .mypy_cache .ruff_cache .hypothesis

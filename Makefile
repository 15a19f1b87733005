# The two commands of the README's quickstart (`make demo`, `make test`). Each does its own
# set-up on first use (scripts/setup.sh: Python 3.12, Debian packages, .venv from uv.lock).
.PHONY: demo test test-slow setup lint bench

setup:
	@bash scripts/setup.sh

demo: setup
	.venv/bin/mimic demo

test:
	@bash scripts/test.sh

test-slow:
	@bash scripts/test.sh -m slow

lint: setup
	.venv/bin/ruff check mimic tests && .venv/bin/ruff format --check mimic tests
	.venv/bin/mypy mimic

bench: setup
	.venv/bin/mimic bench

#!/usr/bin/env bash
# The test command of the README (`make test`): set up on first use, run the default test tier,
# and explain pytest's exit status. Extra arguments go to pytest (e.g. `-m slow`).
set -uo pipefail
cd "$(dirname "$0")/.."
MIMIC_SETUP_EXTRA_APT="chromium" bash scripts/setup.sh || exit 1
.venv/bin/pytest "$@"
rc=$?
case $rc in
  0) echo "test: all selected tests passed" ;;
  1) echo "test: some tests failed" ;;
  2) echo "test: the test run was interrupted" ;;
  3) echo "test: pytest internal error" ;;
  4) echo "test: pytest usage error" ;;
  5) echo "test: pytest collected no tests (treated as a failure)" ;;
  *) echo "test: pytest exited with $rc" ;;
esac
exit $rc

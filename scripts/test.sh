#!/usr/bin/env bash
# The test suite: sets up .venv if needed (scripts/bootstrap.sh), then runs pytest on test/.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -m "not slow" -x   or   ... test/test_dmp.py
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/bootstrap.sh
source scripts/env.sh
echo "test.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
where=(test)  # the whole suite, unless the arguments name test files or directories themselves
for a in "$@"; do [[ "$a" != -* && -e "${a%%::*}" ]] && where=(); done
rc=0
python -m pytest -q --durations=12 "${where[@]}" "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
  echo "test.sh: FAILED: pytest collected no tests (exit 5); check test/ and the arguments: $*" >&2
  exit 1
fi
exit "$rc"

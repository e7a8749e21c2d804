#!/usr/bin/env bash
# The test command: installs the tools the tests need (the rerun command, to verify
# recordings), then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
DEXPLAN_RERUN=$(bash scripts/setup-rerun.sh)
export DEXPLAN_RERUN
cargo test "$@"

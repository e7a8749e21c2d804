#!/usr/bin/env bash
# The test command: installs what the tests need (the rerun command, to verify recordings, and
# libmujoco 3.17.0, for the MuJoCo backend), then runs every test with the MuJoCo backend built.
set -euo pipefail
cd "$(dirname "$0")/.."
DEXPLAN_RERUN=$(bash scripts/setup-rerun.sh)
MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)
export DEXPLAN_RERUN MUJOCO_DYNAMIC_LINK_DIR
cargo test --features mujoco "$@"

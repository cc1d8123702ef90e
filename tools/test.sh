#!/usr/bin/env bash
# Runs the whole test suite in the project's venv, isolated from other ROS 2 traffic on this machine.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
export PYTHONDONTWRITEBYTECODE=1
echo "ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
exec .venv/bin/python -m pytest "$@"

#!/usr/bin/env bash
# The main job: check the examples, then run the desk robots' mission for real over ROS 2
# (examples/desk: three robot processes started by `tdl launch`, a mission sent by `tdl mission`).
set -euo pipefail
cd "$(dirname "$0")/.."
TDL=.venv/bin/tdl
$TDL check examples/
if ! .venv/bin/python -c 'import rclpy' >/dev/null 2>&1; then
  echo "demo: rclpy is not installed here (ROS=0?): the examples were checked, no mission was run"
  exit 0
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
$TDL build examples/desk -o build/desk
$TDL launch build/desk --dry-run >/dev/null   # colcon build when stale
$TDL launch build/desk --no-build >build/desk/launch.log 2>&1 &
robots=$!
stop() { kill -TERM "$robots" 2>/dev/null || true; wait "$robots" 2>/dev/null || true; }
trap stop EXIT
status=0
$TDL mission submit examples/desk/mission.json --build build/desk --id demo-$$ --wait --timeout 60 || status=$?
echo "--- what the robots logged (build/desk/launch.log):"
grep -E "hello|auctioneer|award " build/desk/launch.log | sed -E 's/\[INFO\] \[[0-9.]+\] //' || true
exit $status

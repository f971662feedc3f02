#!/usr/bin/env bash
# The main job, on the embedded zenoh default (loopback peers that find each
# other by multicast scouting; no router): start the simulated arm driver and
# the agent daemon, hand the daemon the shipped demo trees over the bus, wait
# for each outcome, and stop both cleanly with SIGTERM.
set -uo pipefail
groundling arm --realtime --quiet &
arm=$!
groundling daemon --quiet &
daemon=$!
trap 'kill -TERM "$daemon" "$arm" 2>/dev/null; wait "$daemon" "$arm" 2>/dev/null' EXIT
groundling task submit demo --wait --connect-timeout 15 || exit $?
groundling task submit arm_tour --wait --connect-timeout 15 --timeout 120

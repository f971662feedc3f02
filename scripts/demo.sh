#!/usr/bin/env bash
# The main job: start the agent daemon on the embedded zenoh default (a loopback
# peer, no router), hand it the shipped demo tree over the bus, wait for the
# outcome, and stop the daemon cleanly with SIGTERM.
set -uo pipefail
groundling daemon --quiet &
daemon=$!
trap 'kill -TERM "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null' EXIT
groundling task submit demo --wait --connect-timeout 15
status=$?
exit "$status"

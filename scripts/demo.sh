#!/usr/bin/env bash
# The main job: a complete game of chess played headless on the embedded default
# (a private simulated arm on loopback, no router, no server). The robot plays
# White with the strongest engine installed (stockfish, gnuchess, or the built-in
# one) against a simulated person who sometimes makes an illegal move; every move
# is narrated on the console (and spoken into WAV files under demo-audio/ when
# espeak-ng is installed). The game's PGN is appended to demo.pgn.
set -uo pipefail
audio=()
if command -v espeak-ng >/dev/null 2>&1; then
    audio=(--audio-dir demo-audio)
fi
exec groundling chess play --opponent simhuman --skill 20 --illegal-rate 0.1 --seed 0 --pgn demo.pgn "${audio[@]}"

#!/usr/bin/env bash
# The README's demo: installs what is missing, builds, trains the default model (cached in
# models/default.tdbn after the first run), starts tdbn-server, streams 12 s with the control
# switched walk -> run -> bend mid-stream into out/demo.bvh and out/demo.csv, prints a summary and
# stops the server, and draws out/demo.png.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh release
BIN=build/release/dist/bin
PORT=${TDBN_DEMO_PORT:-50151}

if [ ! -f models/default.tdbn ] || [ models/default.recipe -nt models/default.tdbn ]; then
  echo "demo: training the default model (once; cached in models/default.tdbn)"
  "$BIN/tdbn-train" --recipe models/default.recipe --out models/default.tdbn
fi

mkdir -p out
"$BIN/tdbn-server" --models=models --listen="127.0.0.1:$PORT" 2> out/demo-server.log &
server=$!
trap 'kill "$server" 2>/dev/null || true' EXIT
for _ in $(seq 1 50); do
  "$BIN/tdbn-client" health --server="127.0.0.1:$PORT" >/dev/null 2>&1 && break
  sleep 0.2
done

"$BIN/tdbn-client" stream --server="127.0.0.1:$PORT" --model=default --seconds=12 \
  --control="0s:walk,4s:run,8s:bend" --bvh=out/demo.bvh --csv=out/demo.csv

kill -TERM "$server"
wait "$server" && echo "demo: server stopped cleanly" || echo "demo: server exited with status $?"
trap - EXIT
"$BIN/tdbn-render" --bvh=out/demo.bvh --out=out/demo.png --step=6 \
  --segments="0:walk,160:run,320:bend" --title="tdbn: generated walk, run, bend (control switched at 4 s and 8 s)"
echo "demo: wrote out/demo.bvh (open in Blender: File > Import > Motion Capture), out/demo.csv, out/demo.png"

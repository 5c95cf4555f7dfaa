#!/usr/bin/env bash
# Soak test: a tdbn-server and a tdbn-load with N REALTIME sessions for S seconds on loopback,
# sampling the server's RSS every few seconds. Reports frames, gaps, p99 lateness and RSS after
# warm-up vs at the end. Exits non-zero on frame gaps/repeats, stream or create errors, a server
# that died, or RSS growth after warm-up beyond the bound.
#
# RSS bound: after warm-up (every session attached and its resume window full: by default the
# first third of the run, at most 20 s) the server's RSS may grow by at most
# max(--rss-slack-mb, --rss-slack-percent of the warm RSS); defaults 16 MB and 10%. Allocator
# noise stays well inside that; a per-frame or per-write leak at 40 fps x N sessions does not.
#
#   scripts/soak.sh [--sessions 2000] [--seconds 300] [--build build/release] [--model default]
#                   [--per-stream 1]   (sessions per StreamMotion call; > 1 uses attach_many)
#                   [--sample-every 5] [--warmup S] [--rss-slack-mb 16] [--rss-slack-percent 10]
#                   [--max-p99-ms X]   (optional: also fail if the steady p99 exceeds X ms)
set -euo pipefail
cd "$(dirname "$0")/.."

sessions=2000
seconds=300
build=build/release
model=default
sample_every=5
warmup=""
slack_mb=16
slack_percent=10
max_p99=""
per_stream=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --sessions) sessions="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --model) model="$2"; shift 2 ;;
    --per-stream) per_stream="$2"; shift 2 ;;
    --sample-every) sample_every="$2"; shift 2 ;;
    --warmup) warmup="$2"; shift 2 ;;
    --rss-slack-mb) slack_mb="$2"; shift 2 ;;
    --rss-slack-percent) slack_percent="$2"; shift 2 ;;
    --max-p99-ms) max_p99="$2"; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
if [[ -z "$warmup" ]]; then
  warmup=$(( seconds / 3 < 20 ? seconds / 3 : 20 ))
fi
server_bin="$build/server/tdbn-server"
load_bin="$build/client/tdbn-load"
for b in "$server_bin" "$load_bin"; do
  [[ -x "$b" ]] || { echo "soak.sh: $b not built (scripts/build.sh, or --build DIR)" >&2; exit 2; }
done

# A fresh clone has no trained model: train the default one (cached, as scripts/demo.sh does).
if [[ "$model" == default ]] &&
  { [[ ! -f models/default.tdbn ]] || [[ models/default.recipe -nt models/default.tdbn ]]; }; then
  echo "soak.sh: training models/default.tdbn (once)"
  "$build/tools/train/tdbn-train" --recipe models/default.recipe --out models/default.tdbn
fi

work=$(mktemp -d /tmp/tdbn-soak.XXXXXX)
server_pid=""
load_pid=""
cleanup() {
  [[ -n "$load_pid" ]] && kill "$load_pid" 2>/dev/null || true
  if [[ -n "$server_pid" ]]; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

"$server_bin" --models models --listen 127.0.0.1:0 --max_sessions $((sessions + 16)) \
  2> "$work/server.log" &
server_pid=$!
port=""
for _ in $(seq 1 200); do
  port=$(sed -n 's/.*listening on port \([0-9]*\).*/\1/p' "$work/server.log" | head -1)
  [[ -n "$port" ]] && break
  kill -0 "$server_pid" 2>/dev/null || break
  sleep 0.1
done
if [[ -z "$port" ]]; then
  echo "soak.sh: tdbn-server did not start:" >&2
  cat "$work/server.log" >&2
  exit 1
fi

rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$server_pid/status" 2>/dev/null || echo 0; }

echo "soak: $sessions REALTIME sessions ($per_stream per stream) x ${seconds}s, model $model, server pid $server_pid" \
  "port $port; RSS every ${sample_every}s, warm-up ${warmup}s"
start=$(date +%s)
"$load_bin" --server "127.0.0.1:$port" --model "$model" --sessions "$sessions" \
  --seconds "$seconds" --sessions-per-stream "$per_stream" --json \
  > "$work/load.json" 2> "$work/load.err" &
load_pid=$!
warm_rss=""
max_rss=0
last_rss=0
while kill -0 "$load_pid" 2>/dev/null; do
  sleep "$sample_every"
  kill -0 "$server_pid" 2>/dev/null || break
  now=$(( $(date +%s) - start ))
  rss=$(rss_kb)
  # Samples after the streams ended (closing sessions frees memory) would flatter the end figure.
  (( now <= seconds )) || continue
  [[ "$rss" -gt 0 ]] || continue
  last_rss=$rss
  (( rss > max_rss )) && max_rss=$rss
  if [[ -z "$warm_rss" && $now -ge $warmup ]]; then warm_rss=$rss; fi
  printf '  t=%4ds  server RSS %7.1f MB\n' "$now" "$(awk -v k="$rss" 'BEGIN {print k / 1024}')"
done
load_rc=0
wait "$load_pid" || load_rc=$?
load_pid=""

fail=0
if ! kill -0 "$server_pid" 2>/dev/null; then
  echo "FAIL: tdbn-server died during the soak" >&2
  tail -5 "$work/server.log" >&2
  fail=1
fi
json=$(cat "$work/load.json")
if [[ -z "$json" ]]; then
  echo "FAIL: tdbn-load gave no report (exit $load_rc):" >&2
  cat "$work/load.err" >&2
  exit 1
fi
field() { sed -n "s/.*\"$1\":\([-0-9.e+]*\).*/\1/p" <<< "$json" | head -1; }
# The value of "$2" inside the object "$1" (lateness_ms / steady_lateness_ms).
sub_field() { sed -n "s/.*\"$1\":{[^}]*\"$2\":\([-0-9.e+]*\).*/\1/p" <<< "$json" | head -1; }
frames=$(field frames)
expected=$(field expected_frames)
gaps=$(field gaps)
repeats=$(field repeats)
short=$(field short_streams)
errors=$(field errors)
p99=$(sub_field lateness_ms p99)
steady_p99=$(sub_field steady_lateness_ms p99)
p50=$(sub_field steady_lateness_ms p50)
fps=$(field frames_per_second)
first_error=$(sed -n 's/.*"first_error":"\([^"]*\)".*/\1/p' <<< "$json")

echo "soak result:"
echo "  frames        $frames of $expected ($fps frames/s)"
echo "  gaps          $gaps   repeats $repeats   short streams $short   errors $errors"
echo "  lateness      p99 ${p99} ms; after each stream's first second: p50 ${p50} ms, p99 ${steady_p99} ms"
[[ -n "$first_error" ]] && echo "  first error   $first_error"
if [[ -z "$warm_rss" ]]; then warm_rss=$last_rss; fi
growth_kb=$(( last_rss - warm_rss ))
bound_kb=$(( slack_mb * 1024 ))
pct_kb=$(( warm_rss * slack_percent / 100 ))
(( pct_kb > bound_kb )) && bound_kb=$pct_kb
mb() { awk -v k="$1" 'BEGIN {printf "%.1f", k / 1024}'; }
echo "  server RSS    warm-up $(mb "$warm_rss") MB, end $(mb "$last_rss") MB, max $(mb "$max_rss") MB;" \
  "growth $(mb "$growth_kb") MB (bound $(mb "$bound_kb") MB)"

if [[ "$gaps" != "0" || "$repeats" != "0" ]]; then echo "FAIL: frame gaps or repeats" >&2; fail=1; fi
if [[ "$errors" != "0" || "$short" != "0" ]]; then
  echo "FAIL: $errors errors, $short short streams" >&2
  fail=1
fi
if (( growth_kb > bound_kb )); then echo "FAIL: server RSS grew after warm-up" >&2; fail=1; fi
if [[ -n "$max_p99" ]] && awk -v p="$steady_p99" -v m="$max_p99" 'BEGIN {exit !(p > m)}'; then
  echo "FAIL: steady p99 ${steady_p99} ms > ${max_p99} ms" >&2
  fail=1
fi
if (( load_rc != 0 && fail == 0 )); then echo "FAIL: tdbn-load exited $load_rc" >&2; fail=1; fi
(( fail == 0 )) && echo "soak: PASS"
exit "$fail"

#!/usr/bin/env bash
# The container test: builds docker/Dockerfile, runs the image, checks health (the host's client,
# then the image's own HEALTHCHECK), streams a few
# seconds from it with the host's tdbn-client while changing the control mid-stream, copies a model
# in and has it served after SIGHUP, then stops it with SIGTERM and checks that it exits cleanly
# and in time. Uses docker or podman, whichever works;
# without either it reports itself SKIPPED (in CI, where .ci/run prepares podman, that is an error).
set -euo pipefail
cd "$(dirname "$0")/.."
CLIENT=${TDBN_CLIENT:-build/release/dist/bin/tdbn-client}
IMAGE=tdbn:test
NAME=tdbn-test-$$
PORT=${TDBN_DOCKER_TEST_PORT:-$((40000 + RANDOM % 20000))}

engine=""
if command -v docker >/dev/null && docker info >/dev/null 2>&1; then
  engine=docker
elif command -v podman >/dev/null && podman info >/dev/null 2>&1; then
  engine=podman
fi
if [ -z "$engine" ]; then
  if [ "${CI:-}" = true ]; then
    echo "docker-test: FAILED: no working docker or podman in CI" >&2
    exit 1
  fi
  echo "docker-test: SKIPPED (no working docker or podman on this machine)"
  exit 0
fi
[ -x "$CLIENT" ] || { echo "docker-test: FAILED: $CLIENT not built" >&2; exit 1; }

build_flags=(--network host)
# podman builds OCI images by default, which drop HEALTHCHECK: build Docker's format.
[ "$engine" = podman ] && build_flags+=(--pull=never --format docker)
out=$(mktemp -d)
cleanup() {
  "$engine" rm -f "$NAME" >/dev/null 2>&1 || true
  rm -rf "$out"
}
trap cleanup EXIT

echo "docker-test: building $IMAGE with $engine"
t0=$(date +%s)
"$engine" build "${build_flags[@]}" -t "$IMAGE" -f docker/Dockerfile . > build/docker-build.log 2>&1 \
  || { tail -40 build/docker-build.log; echo "docker-test: FAILED: image build" >&2; exit 1; }
echo "docker-test: image built in $(( $(date +%s) - t0 )) s"

"$engine" run -d --init --network host --name "$NAME" -e TDBN_HEALTH_PORT="$PORT" "$IMAGE" \
  --listen="127.0.0.1:$PORT" >/dev/null
for _ in $(seq 1 60); do
  "$CLIENT" health --server="127.0.0.1:$PORT" >/dev/null 2>&1 && break
  sleep 1
done
"$CLIENT" health --server="127.0.0.1:$PORT" \
  || { "$engine" logs "$NAME" | tail -20; echo "docker-test: FAILED: not healthy" >&2; exit 1; }

# The image's own HEALTHCHECK, as the engine runs it (podman runs it on demand here: it has no
# systemd timers in CI).
healthy=""
for _ in $(seq 1 30); do
  if [ "$engine" = podman ]; then
    "$engine" healthcheck run "$NAME" >/dev/null 2>&1 && healthy=yes
  else
    [ "$("$engine" inspect -f '{{.State.Health.Status}}' "$NAME")" = healthy ] && healthy=yes
  fi
  [ -n "$healthy" ] && break
  sleep 1
done
[ -n "$healthy" ] \
  || { "$engine" inspect -f '{{json .State.Health}}' "$NAME"; echo "docker-test: FAILED: the image's HEALTHCHECK never passed" >&2; exit 1; }
echo "docker-test: the image's HEALTHCHECK passes"

"$CLIENT" stream --server="127.0.0.1:$PORT" --model=default --seconds=4 \
  --control="0s:walk,2s:run" --csv="$out/stream.csv" --bvh="$out/stream.bvh"
frames=$(( $(wc -l < "$out/stream.csv") - 1 ))
controls=$(tail -n +2 "$out/stream.csv" | cut -d, -f3 | sort -u | tr '\n' ' ')
echo "docker-test: streamed $frames frames; controls seen: $controls"
[ "$frames" -ge 150 ] || { echo "docker-test: FAILED: expected >= 150 frames" >&2; exit 1; }
case "$controls" in *walk*run*|*run*walk*) ;; *) echo "docker-test: FAILED: control change not seen" >&2; exit 1;; esac

# A model copied into the running container's models directory is served after SIGHUP, which
# reaches the server through the container's init.
"$engine" cp "$NAME:/opt/tdbn/models/default.tdbn" "$out/second.tdbn"
"$engine" cp "$out/second.tdbn" "$NAME:/opt/tdbn/models/second.tdbn"
"$engine" kill -s HUP "$NAME" >/dev/null
listed=""
for _ in $(seq 1 50); do
  listed=$("$CLIENT" models --server="127.0.0.1:$PORT" 2>/dev/null || true)
  case "$listed" in *second*) break ;; esac
  sleep 0.2
done
case "$listed" in
  *second*) echo "docker-test: SIGHUP served a model copied into the container" ;;
  *) "$engine" logs "$NAME" | tail -20; echo "docker-test: FAILED: model not served after SIGHUP" >&2; exit 1 ;;
esac
t0=$(date +%s)
"$engine" stop -t 10 "$NAME" >/dev/null
took=$(( $(date +%s) - t0 ))
code=$("$engine" inspect -f '{{.State.ExitCode}}' "$NAME")
echo "docker-test: stopped with SIGTERM in ${took} s, exit code $code"
[ "$code" = 0 ] || { "$engine" logs "$NAME" | tail -20; echo "docker-test: FAILED: exit code $code" >&2; exit 1; }
[ "$took" -lt 10 ] || { echo "docker-test: FAILED: did not exit before the stop timeout" >&2; exit 1; }
echo "docker-test: PASSED"

#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs every CTest label
# (unit, integration, behaviour), then the container test (scripts/docker-test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh release
ctest --preset release -j "$(nproc)"
scripts/docker-test.sh

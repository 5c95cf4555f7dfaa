#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs every CTest label
# (unit, integration, behaviour), a 30 s soak of 200 REALTIME sessions (scripts/soak.sh: no gaps,
# no errors, flat server RSS), the unit and integration tests again under ASan + UBSan
# (scripts/sanitize.sh asan), the server and client tests under ThreadSanitizer
# (scripts/sanitize.sh tsan), each fuzz harness for 30 s (scripts/fuzz.sh), then the container test
# (scripts/docker-test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh release
ctest --preset release -j "$(nproc)"
scripts/soak.sh --sessions 200 --seconds 30
scripts/sanitize.sh asan  # ASan + UBSan build of the unit and integration tests, zero reports
scripts/sanitize.sh tsan  # TSan build of the server_* and client_* tests, zero reports
scripts/fuzz.sh 30  # every libFuzzer harness 30 s (2 at a time) from its seed corpus; a crash fails
scripts/docker-test.sh

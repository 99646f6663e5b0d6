#!/usr/bin/env bash
# Installs the Debian packages (idempotent) and builds the release preset with 2 jobs: every
# target, or only the targets named (scripts/build.sh shelly: the command line alone).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release ${1:+--target "$@"}

#!/usr/bin/env bash
# Installs the Debian packages (idempotent) and builds the release preset with 2 jobs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release

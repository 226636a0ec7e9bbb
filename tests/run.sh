#!/usr/bin/env bash
# Installs what the tests need (cached outside the repo) and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release

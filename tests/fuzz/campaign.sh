#!/bin/sh
# The long fuzzing campaign: FUZZ_CASES damaged inputs per decoder (default
# 10000), in-process, from seed FUZZ_SEED (default 1). Prints cases, unique failures, time and
# peak memory per decoder; failing inputs go to target/fuzz-failures/<decoder>/ (keep them
# under tests/fuzz/regressions/<decoder>/, named after what they broke).
set -e
cd "$(dirname "$0")/../.."
exec cargo test --release --test fuzz_decoders -- --ignored --nocapture --exact fuzz_campaign

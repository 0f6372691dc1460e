#!/bin/sh
# Soak (not in CI): the four services at --speed 10 for 30 simulated minutes (~3.5 min of wall
# time) with a random SIGKILL of the controller, obstacle-gen or logger every 5-15 s, each
# restarted at once. Prints resident memory over time, message loss and recovery times.
#
#   deploy/soak.sh                         # 1800 simulated s at --speed 10, seed 1
#   HEXA_SOAK_SIM_S=600 HEXA_SOAK_SEED=7 deploy/soak.sh
#
# The short version (300 simulated s) runs in CI as `soak_short` in tests/soak.rs.
set -eu
cd "$(dirname "$0")/.."
exec cargo test --release -p hexa-tests --test soak -- --ignored --nocapture --exact soak_long

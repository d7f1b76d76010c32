#!/usr/bin/env bash
# Records the main job's default output (the table quoted in the README) and its files.
# Usage: bash benchmarks/record_main_job.sh   (from the repository root, package installed)
set -euo pipefail
out=benchmarks/results/evaluate
mkdir -p "$out"
kinexplore evaluate --out "$out" --no-progress | tee "$out/table.txt"

#!/usr/bin/env bash
# `make all` from a fresh clone (environment creation included) and again with nothing
# changed, on a temporary clone of this checkout's HEAD; prints both wall-clock times.
# Usage: benchmarks/bench_make_all.sh [REPO]   (default: the checkout this script is in)
set -euo pipefail
repo=$(cd "${1:-$(dirname "$0")/..}" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
git clone --quiet "$repo" "$work/hp115id"
cd "$work/hp115id"
export HP115ID_REFERENCE_DATA="${HP115ID_REFERENCE_DATA:-$repo/../shared/reference-data}"
seconds() { local start end; start=$(date +%s.%N); "$@" > "$work/log" 2>&1 || { tail -30 "$work/log"; exit 1; }; end=$(date +%s.%N); echo "$end - $start" | bc; }
fresh=$(seconds make all)
again=$(seconds make all)
printf '   make all, fresh clone (environment included): %6.1f s  (target <= 60 s)\n' "$fresh"
printf '   make all again, nothing changed:              %6.1f s  (target <= 2 s)\n' "$again"

#!/usr/bin/env bash
# Wall time of `armctl report` (every experiment of the lab report on the simulated arm,
# with its CSVs, figures and report.md): RUNS runs into a fresh directory each, the median
# and the range, printed as the rows of BENCHMARKS.md's section "armctl report".
#
#   benches/report.sh [ARMCTL] [RUNS]     # default target/release/armctl, 5 runs
#
# Not a section of the suite (a suite run rewrites BENCHMARKS.md: paste the section back).
set -euo pipefail
armctl=${1:-target/release/armctl}
runs=${2:-5}
[ -x "$armctl" ] || { echo "report.sh: $armctl is not built (cargo build --release -p armctl)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
times=()
for i in $(seq 1 "$runs"); do
    start=$(date +%s.%N)
    "$armctl" report --out "$tmp/run$i" >/dev/null
    end=$(date +%s.%N)
    times+=("$(echo "$end - $start" | bc -l)")
done
sorted=$(printf '%s\n' "${times[@]}" | sort -g)
median=$(echo "$sorted" | sed -n "$(( (runs + 1) / 2 ))p")
min=$(echo "$sorted" | head -1)
max=$(echo "$sorted" | tail -1)
files=$(ls "$tmp/run1" | wc -l)
bytes=$(du -sb "$tmp/run1" | cut -f1)
periods=$(( $(cat "$tmp"/run1/*.csv | wc -l) - $(ls "$tmp"/run1/*.csv | wc -l) ))
printf '| armctl report (%s, %d runs) | median %.2f s (%.2f–%.2f s) |\n' "$armctl" "$runs" "$median" "$min" "$max"
printf '| what it wrote | %d files, %.1f MB; %d simulated periods (%.1f s of arm time) |\n' \
    "$files" "$(echo "$bytes / 1000000" | bc -l)" "$periods" "$(echo "$periods / 1000" | bc -l)"
printf '| machine | %s, %s CPUs, load average at start %s |\n' \
    "$(uname -r)" "$(nproc)" "$(cut -d' ' -f1-3 /proc/loadavg)"

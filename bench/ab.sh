#!/usr/bin/env bash
# A/B timing of two bidirlab binaries on one core, for changes to the hot paths that are too
# small for `bidirlab bench` to tell apart on a shared, noisy host.
#
#   A=old/bidirlab B=new/bidirlab bench/ab.sh ROUNDS SCENE INTEGRATOR SPP [THREADS]
#
# Each round renders SCENE at 256x256, max depth 8, SPP samples per pixel with both binaries,
# pinned to core 1 (`taskset -c 1`), the order swapped every round so that a slow stretch of
# the host falls on both. It prints each round and, at the end, the medians of the two rates
# and the median of the rounds' ratios B/A: the latter is the figure to quote, since a ratio
# taken within one round cancels most of the host's drift. Run the same binary as A and B
# first (an A/A run) to see how far from 1 the noise alone puts it.
set -euo pipefail
if (($# < 4)) || [[ -z "${A:-}" || -z "${B:-}" ]]; then
    echo "usage: A=BINARY B=BINARY $0 ROUNDS SCENE INTEGRATOR SPP [THREADS]" >&2
    exit 2
fi
rounds=$1 scene=$2 integrator=$3 spp=$4 threads=${5:-1}
out=$(mktemp --suffix=.exr)
trap 'rm -f "$out"' EXIT
# The render's summary line reads "...: N spp in T s, R M samples/s, ...": print R.
rate() {
    taskset -c 1 "$1" render "$scene" -i "$integrator" --width 256 --height 256 --spp "$spp" \
        --threads "$threads" --max-depth 8 -o "$out" --quiet |
        sed -nE 's/.* ([0-9.]+) M samples\/s.*/\1/p'
}
rates_a=() rates_b=() ratios=()
for ((round = 0; round < rounds; round++)); do
    if ((round % 2 == 0)); then a=$(rate "$A"); b=$(rate "$B"); else b=$(rate "$B"); a=$(rate "$A"); fi
    rates_a+=("$a") rates_b+=("$b")
    ratios+=("$(python3 -c "print($b / $a)")")
    echo "round $round: A $a, B $b M samples/s, B/A ${ratios[-1]}"
done
python3 - "${rates_a[*]}" "${rates_b[*]}" "${ratios[*]}" <<'PY'
import statistics, sys
a, b, r = ([float(x) for x in arg.split()] for arg in sys.argv[1:4])
print(f"median A {statistics.median(a):.4f}, median B {statistics.median(b):.4f} M samples/s; "
      f"median of the rounds' ratios B/A {statistics.median(r):.4f} ({len(r)} rounds)")
PY

#!/usr/bin/env bash
# Runs one fuzz target for a fixed budget: fuzz/run.sh TARGET SECONDS [extra libFuzzer flags]
#
# Installs cargo-fuzz when missing (it needs the nightly toolchain: `rustup toolchain install
# nightly`), seeds the target's corpus from the repository's own files, and runs libFuzzer
# with a 2 s timeout per input (a file under 1 MB that takes longer is a hang) and an RSS
# limit (an input that makes the loader allocate beyond the fuzzing limits of fuzz/src/lib.rs
# is an allocation no limit bounds). Exits non-zero on a finding; the input that found it is
# in fuzz/artifacts/TARGET/. The last lines give the executions and the seconds run.
set -euo pipefail
target=${1:?usage: fuzz/run.sh TARGET SECONDS}
seconds=${2:?usage: fuzz/run.sh TARGET SECONDS}
shift 2
cd "$(dirname "$0")"
root=$(cd .. && pwd)

if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "== installing cargo-fuzz"
    cargo +nightly install cargo-fuzz --locked
fi

# The corpus: libFuzzer's findings so far (kept between runs, not committed) plus the seeds:
# the committed hostile inputs of fuzz/seeds/TARGET and the repository's own scenes and images.
corpus=corpus/$target
mkdir -p "$corpus"
[ -d "seeds/$target" ] && cp -n "seeds/$target"/* "$corpus"/ 2>/dev/null || true
case $target in
    gltf_bytes)
        # The small built-in scenes (the large ones would only slow every execution down).
        for f in cornell-box door glossy-corner; do cp -n "$root/assets/$f.gltf" "$corpus"/; done
        ;;
    image_read)
        cp -n "$root/tests/data/lamp-caustic-mask.png" "$root/tests/data/cornell-box.exr" "$corpus"/
        ;;
esac

# Built in the release profile, as the shipped binary is without debug assertions (but with the
# dependencies at opt-level 1: fuzz/Cargo.toml says why), with AddressSanitizer and with
# overflow checks: obvhs validates every BVH it builds when debug assertions are on, and its
# assertion on the tree's depth fired on a scene of many coincident instances (see the README,
# "Bad input"; exact copies are now built once, nearly coincident ones can still deepen it),
# which would stop every run at the same place.
export RUSTFLAGS="${RUSTFLAGS:-} -Coverflow-checks=on"
cargo +nightly fuzz build -O "$target"
# RSS: the fuzzing limits admit about 100 MiB of scene; 2 GiB leaves room for the fuzzer and
# catches any allocation that escapes them (libFuzzer's malloc limit defaults to the same).
# cargo-fuzz prints a failing input in full as a byte list: lines are cut to stay readable.
cargo +nightly fuzz run -O "$target" "$corpus" -- \
    -max_total_time="$seconds" -timeout=2 -rss_limit_mb=2048 -max_len=1048576 \
    -print_final_stats=1 "$@" 2>&1 | cut -c1-400

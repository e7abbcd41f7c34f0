#!/bin/sh
# Renders the Mitsuba references of the issue-10 scenes into tests/data/ (see its README.md):
# each integrator twice (halves A and B, different seeds), unlimited depth, llvm_ad_rgb with
# 2 threads; the raw halves, the blends and the statistics stay in $WORK.
#   sh bench/mitsuba/render_references.sh [scene ...]      (default: all four)
set -e
cd "$(dirname "$0")"
WORK=${WORK:-/tmp/bidirlab-ref-work}
OUT=../../tests/data
run() { name=$1; shift; nice -n 15 python3 render_reference.py "../../assets/$name.gltf" --work "$WORK" --out "$OUT" "$@"; }
scenes="$*"
[ -n "$scenes" ] || scenes="veach-mis lamp-caustic glossy-corner door"
for s in $scenes; do
  case $s in
    veach-mis)     run veach-mis --path-spp 16384 ;;
    lamp-caustic)  run lamp-caustic --path-spp 4096 --ptracer-spp 32768 ;;
    glossy-corner) run glossy-corner --path-spp 16384 ;;
    door)          run door --path-spp 512 --ptracer-spp 4096 ;;
    *) echo "unknown scene $s" >&2; exit 1 ;;
  esac
done

#!/usr/bin/env bash
# The window test: starts the real viewer binary under Xvfb on Mesa's software Vulkan, waits for
# a few passes, screenshots the screen, and checks that the render area shows the scene (not a
# blank or black window) and that the statistics advance. Usage:
#   .ci/window-test.sh [LOG_DIR]      (needs `cargo build --release` and .ci/setup-viewer.sh)
# The screenshot, the viewer's output and the checks stay in LOG_DIR (default
# target/window-test) as the run's artefacts.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "${1:-target/window-test}")
mkdir -p "$out"
bin=$(realpath target/release/bidirlab)
export WGPU_BACKEND=vulkan
rm -f "$out"/window.png "$out"/viewer-stdout.txt

# Inside Xvfb: start the viewer, wait until it reports 8 spp on screen, screenshot, close.
xvfb-run -a -s "-screen 0 1280x800x24" bash -c '
    out=$1; bin=$2
    "$bin" view cornell-box --fresh --print-stats --window 1280x800 --exit-after 90 \
        >"$out/viewer-stdout.txt" 2>"$out/viewer-stderr.txt" &
    pid=$!
    for _ in $(seq 1 120); do
        if grep -Eq "shown_spp=([8-9]|[1-9][0-9]+) " "$out/viewer-stdout.txt" 2>/dev/null; then break; fi
        kill -0 $pid 2>/dev/null || break
        sleep 0.5
    done
    sleep 2
    import -window root "$out/window.png"
    sleep 1.5
    kill $pid 2>/dev/null || true
    wait $pid 2>/dev/null || true
' _ "$out" "$bin"

fail() { echo "window test: FAIL: $*" | tee -a "$out/checks.txt"; exit 1; }
: >"$out/checks.txt"
[ -s "$out/window.png" ] || fail "no screenshot (viewer stderr: $(tail -5 "$out/viewer-stderr.txt"))"
lines=$(grep -c '^stats ' "$out/viewer-stdout.txt" || true)
[ "$lines" -ge 3 ] || fail "the viewer printed $lines stats lines"
first=$(grep '^stats ' "$out/viewer-stdout.txt" | head -1 | sed -E 's/.* spp=([0-9]+) .*/\1/')
last=$(grep '^stats ' "$out/viewer-stdout.txt" | tail -1 | sed -E 's/.* spp=([0-9]+) .*/\1/')
[ "$last" -gt "$first" ] || fail "spp did not advance ($first -> $last)"
echo "stats advance: spp $first -> $last over $lines lines" | tee -a "$out/checks.txt"

# The render area, as the viewer reported it: image_rect=X,Y,W,H (points = pixels on Xvfb).
rect=$(grep '^stats ' "$out/viewer-stdout.txt" | tail -1 | sed -E 's/.*image_rect=([0-9]+),([0-9]+),([0-9]+),([0-9]+).*/\3x\4+\1+\2/')
[[ "$rect" =~ ^[0-9]+x[0-9]+\+[0-9]+\+[0-9]+$ ]] || fail "no image_rect in the stats line"
read -r mean sd red green < <(convert "$out/window.png" -crop "$rect" +repage \
    -format '%[fx:mean] %[fx:standard_deviation] %[fx:mean.r] %[fx:mean.g]\n' info:)
echo "render area $rect: mean $mean, deviation $sd, red $red, green $green" | tee -a "$out/checks.txt"
awk -v m="$mean" -v s="$sd" 'BEGIN { exit !(m > 0.08 && m < 0.92 && s > 0.05) }' ||
    fail "the render area is blank or black (mean $mean, deviation $sd)"
# The Cornell box: a red wall on the left, a green one on the right.
read -r lr lg < <(convert "$out/window.png" -crop "$rect" +repage -gravity West -crop 12%x60%+0+0 +repage \
    -format '%[fx:mean.r] %[fx:mean.g]\n' info:)
read -r rr rg < <(convert "$out/window.png" -crop "$rect" +repage -gravity East -crop 12%x60%+0+0 +repage \
    -format '%[fx:mean.r] %[fx:mean.g]\n' info:)
echo "left wall r $lr g $lg, right wall r $rr g $rg" | tee -a "$out/checks.txt"
awk -v a="$lr" -v b="$lg" -v c="$rr" -v d="$rg" 'BEGIN { exit !(a > b + 0.04 && d > c + 0.04) }' ||
    fail "the render area does not show the Cornell box's red and green walls"
echo "window test: ok (screenshot $out/window.png)" | tee -a "$out/checks.txt"

#!/usr/bin/env bash
# Installs what the viewer's tests need, once: Xvfb and xauth (for xvfb-run), Mesa's software
# Vulkan (lavapipe) with the Vulkan loader, which egui_kittest's wgpu renderer and the real
# window use headless, and ImageMagick, whose `import` screenshots the window test. The X
# and Wayland client libraries winit loads at run time are listed too, so a bare machine gets them.
set -euo pipefail
# `time` (GNU time, /usr/bin/time) measures the peak memory of hostile files in tests/cli.rs.
packages=(xvfb xauth mesa-vulkan-drivers libvulkan1 libgl1-mesa-dri imagemagick libwayland-client0
    libx11-6 libx11-xcb1 libxcursor1 libxi6 libxrandr2 libxkbcommon0 libxkbcommon-x11-0 time)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "setup-viewer: installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# wgpu picks lavapipe through the loader; say which backend so snapshots do not vary (GL and
# Vulkan rasterise differently).
echo "setup-viewer: ok (use WGPU_BACKEND=vulkan)"

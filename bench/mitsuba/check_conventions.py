#!/usr/bin/env python3
"""Check the two conventions that trip people, end to end through the glTF files:

1. a KHR_lights_punctual point light's `intensity` × `color` is radiant intensity in W/sr
   (SCENES.md; no candela conversion, no 4π): a Lambertian plane of albedo ρ at distance
   h straight below a light of intensity I has radiance ρ/π · I/h² there;
2. an emissive triangle emits along its counter-clockwise normal only (black base colour:
   its back is black), and the plane it faces receives the irradiance of a one-sided
   Lambertian square emitter of radiance L; the plane behind it gets
   nothing. Expected image means are integrated numerically over the pixels.

Small glTF files are written with bench/scenes/make_scenes.py's writer, converted with
mitsuba_bench.py's converter and rendered with Mitsuba's `path` and `ptracer` at
max_depth 2 (direct light only); with --bidirlab BINARY the same files are rendered by
bidirlab too (`render FILE -i mis --max-depth 2`). Every figure is compared with the
closed form; the script exits non-zero when one is off by more than --tol.

  python3 check_conventions.py --bidirlab /work/main/target/release/bidirlab
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "scenes"))
import make_scenes as ms  # noqa: E402
import mitsuba_bench as mb  # noqa: E402

RHO = 0.5
I_COL, I = (1.0, 0.5, 0.25), 4.0          # point light: W/sr per channel = I × colour
L_COL, L = (1.0, 0.8, 0.6), 10.0          # square emitter radiance per channel
A_HALF, H = 0.1, 1.0                      # emitter half-size and height above the floor


def camera_rays(eye, target, up, fov_deg, n=64):
    """n×n directions spread evenly over a square image (box filter, pinhole)."""
    f = ms.normalize(np.asarray(target, float) - eye)
    z = -f
    x = ms.normalize(np.cross(np.asarray(up, float), z))
    y = np.cross(z, x)
    t = math.tan(math.radians(fov_deg) / 2)
    u = (np.arange(n) + 0.5) / n
    uu, vv = np.meshgrid(u, u)
    d = -z + ((2 * uu - 1) * t)[..., None] * x + ((1 - 2 * vv) * t)[..., None] * y
    return d.reshape(-1, 3) / np.linalg.norm(d.reshape(-1, 3), axis=1, keepdims=True)


def floor_points(eye, dirs):
    t = -eye[1] / dirs[:, 1]
    assert (t > 0).all()
    return eye + t[:, None] * dirs


def point_light_radiance(p, light):
    d = light - p
    r2 = (d * d).sum(axis=1)
    return RHO / math.pi * I * d[:, 1] / r2 ** 1.5  # cos at the floor / d²


def square_light_radiance(p, n=64):
    """ρ/π × irradiance from the one-sided (downward) square at height H, midpoint rule."""
    s = (np.arange(n) + 0.5) / n * 2 * A_HALF - A_HALF
    sx, sz = np.meshgrid(s, s)
    q = np.stack([sx.ravel(), np.full(sx.size, H), sz.ravel()], axis=1)
    dA = (2 * A_HALF / n) ** 2
    d = q[None, :, :] - p[:, None, :]
    r2 = (d * d).sum(axis=2)
    cos_r = d[:, :, 1] / np.sqrt(r2)        # at the floor (normal +Y)
    cos_e = d[:, :, 1] / np.sqrt(r2)        # at the emitter (normal -Y), same angle
    E = L * (cos_r * cos_e / r2).sum(axis=1) * dA
    return RHO / math.pi * E


def scenes(out):
    floor = ms.lambert("floor", (RHO, RHO, RHO))
    big = ms.quad(ms.v3(0, 0, 0), ms.v3(0, 0, 10), ms.v3(10, 0, 0))  # faces +Y
    down, wide = (0, 0, -1), 60.0
    files = {}

    g = ms.Gltf("conv-point", "check: point light intensity is W/sr", (16, 16))
    g.mesh("floor", big, floor)
    light = ms.v3(0, 2.0, 0)
    g.point_light("p", light, I_COL, I)
    eye = ms.v3(0, 1.0, 0)
    g.set_camera(eye, ms.v3(0, 0, 0), wide, up=down)
    m = point_light_radiance(floor_points(eye, camera_rays(eye, ms.v3(0, 0, 0), down, wide)), light).mean()
    files["point"] = (g, [m * c for c in I_COL])

    def emitter_scene(name, eye, target, fov, expect):
        g = ms.Gltf(name, "check: one-sided emitter", (16, 16))
        g.mesh("floor", big, floor)
        ceiling = ms.quad(ms.v3(0, 2 * H, 0), ms.v3(10, 0, 0), ms.v3(0, 0, 10))  # faces -Y
        g.mesh("ceiling", ceiling, ms.lambert("ceiling", (RHO, RHO, RHO)))
        # CCW normal -Y: emits down, towards the floor
        g.mesh("light", ms.quad(ms.v3(0, H, 0), ms.v3(A_HALF, 0, 0), ms.v3(0, 0, A_HALF)),
               ms.emitter("light", L_COL, L))
        g.set_camera(eye, target, fov, up=down)
        return g, expect

    # narrow views that see only the emitter's front (radiance L) or back (black)
    files["front"] = emitter_scene("conv-front", ms.v3(0, 0.5, 0), ms.v3(0, 1, 0), 1.0,
                                   [L * c for c in L_COL])
    files["back"] = emitter_scene("conv-back", ms.v3(0, 1.5, 0), ms.v3(0, 0, 0), 1.0, [0, 0, 0])
    # wide views of the floor it faces and of the ceiling behind it
    eye = ms.v3(0, 0.9, 0)
    m = square_light_radiance(floor_points(eye, camera_rays(eye, ms.v3(0, 0, 0), down, wide, 48))).mean()
    files["floor"] = emitter_scene("conv-floor", eye, ms.v3(0, 0, 0), wide, [m * c for c in L_COL])
    files["ceiling"] = emitter_scene("conv-ceiling", ms.v3(0, 1.1, 0), ms.v3(0, 2, 0), wide, [0, 0, 0])
    paths = {}
    for k, (g, expect) in files.items():
        p = os.path.join(out, f"{g.name}.gltf")
        with open(p, "w") as f:
            f.write(g.to_json())
        paths[k] = (p, expect)
    return paths


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bidirlab", help="bidirlab binary to render the same files with")
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--tol", type=float, default=0.01, help="relative tolerance (absolute 1e-6 for 0)")
    ap.add_argument("--keep", help="write the glTF files here instead of a temp folder")
    args = ap.parse_args()
    mb._setup_llvm_env()
    mi, dr, _ = mb._set_variant("llvm_ad_rgb", 2)
    failed = False
    with tempfile.TemporaryDirectory() as td:
        out = args.keep or td
        os.makedirs(out, exist_ok=True)
        for key, (path, expect) in scenes(out).items():
            rows = []
            for integ in ("path", "ptracer"):
                if integ == "ptracer" and key in ("front",):
                    continue  # ptracer does not see emitters directly
                d, _ = mb.gltf_to_mitsuba_dict(path, td, max_depth=2, spp=args.spp)
                d["integrator"] = {"type": integ, "max_depth": 2}
                img = np.array(mi.render(mi.load_dict(d), spp=args.spp, seed=1), dtype=np.float64)[:, :, :3]
                rows.append((f"mitsuba {integ}", img.mean(axis=(0, 1))))
            if args.bidirlab:
                exr = os.path.join(td, f"{key}.exr")
                subprocess.run([args.bidirlab, "render", path, "-i", "mis", "--max-depth", "2",
                                "--spp", str(args.spp), "-o", exr], check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                rows.append(("bidirlab mis", np.array(mi.Bitmap(exr), dtype=np.float64)[:, :, :3].mean(axis=(0, 1))))
            for who, got in rows:
                ok = all(abs(g - e) <= (args.tol * e if e > 0 else 1e-6) for g, e in zip(got, expect))
                failed |= not ok
                print(f"{key:<8} {who:<17} got {np.array2string(got, precision=5)}  expected "
                      f"{np.array2string(np.array(expect), precision=5)}  {'ok' if ok else 'FAIL'}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()

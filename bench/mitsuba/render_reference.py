#!/usr/bin/env python3
"""Render a converged reference image of a bidirlab glTF scene with Mitsuba 3.

The scene is converted by mitsuba_bench.py's converter (the same triangles, bit for bit,
as PLY files). The reference is a per-pixel blend of Mitsuba's `path` and `ptracer`, each
rendered twice with different seeds ("halves" A and B); the reference is the mean of the
two halves, and the relative difference of the halves' 16×16 block means measures its
noise. Optionally a mask marks the pixels that no Mitsuba integrator renders completely.

Per-pixel classification (first hit of the camera ray, N×N stratified rays per pixel,
traced with Mitsuba's own sensor and BVH):
  * "specular"  the first hit is a delta BSDF (mirror, smooth glass);
  * "emissive"  the first hit is an emitter;
  * otherwise   a non-delta surface (Lambertian or GGX) or nothing.
Blend: pixels with any specular or emissive sub-ray take `path` (ptracer neither sees
lights directly nor connects to the camera through a specular surface); the others take
the scene's "diffuse" integrator (`path` or `ptracer`, see RULES).
Mask (PNG, white = compare, black = leave out), rule "delta": black where any sub-ray
first meets a delta surface (with a point light, whatever is seen through glass or in a
mirror includes specular-diffuse-specular caustics that neither integrator renders).

  python3 render_reference.py ../../assets/door.gltf --work /tmp/ref-work \
      --ptracer-spp 4096 --path-spp 0 --out ../../tests/data
  python3 render_reference.py ../../assets/veach-mis.gltf --preview 64 --preview-integrator path

Raw halves are cached in --work (EXR + JSON per integrator/half/spp) so that the blend,
the mask and the statistics can be recomputed without rendering again.
"""

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mitsuba_bench as mb  # noqa: E402  (converter, LLVM set-up)

# Which integrator is complete on a scene's non-specular, non-emissive pixels, and which
# pixels no integrator renders completely. Why, per scene: see tests/data/README.md.
RULES = {
    "cornell-box": {"diffuse": "path", "mask": None},
    "caustic-glass": {"diffuse": "ptracer", "mask": None},
    "veach-mis": {"diffuse": "path", "mask": None},
    "glossy-corner": {"diffuse": "path", "mask": None},
    "door": {"diffuse": "ptracer", "mask": None},
    "lamp-caustic": {"diffuse": "ptracer", "mask": "delta"},
}


def scene_name(path):
    return os.path.splitext(os.path.basename(path))[0]


def load(mi, gltf_path, tmpdir, integrator, max_depth, rr_depth):
    d, info = mb.gltf_to_mitsuba_dict(gltf_path, tmpdir, max_depth=max_depth, spp=1, rr_depth=rr_depth)
    if integrator != "path":
        d["integrator"] = {"type": integrator, "max_depth": int(max_depth)}
        if rr_depth is not None:
            d["integrator"]["rr_depth"] = int(rr_depth)
    return mi.load_dict(d), info


def classify(mi, dr, scene, width, height, n_sub):
    """Per pixel: fraction of N×N stratified camera rays whose first hit is delta / emissive."""
    sensor = scene.sensors()[0]
    spec = np.zeros((height, width))
    emis = np.zeros((height, width))
    rows_per_batch = max(1, (1 << 22) // (width * n_sub * n_sub))
    for y0 in range(0, height, rows_per_batch):
        rows = min(rows_per_batch, height - y0)
        n = rows * width * n_sub * n_sub
        i = dr.arange(mi.UInt32, n)
        s = i % (n_sub * n_sub)
        p = i // (n_sub * n_sub)
        px = mi.Float(p % width) + (mi.Float(s % n_sub) + 0.5) / n_sub
        py = mi.Float(p // width + y0) + (mi.Float(s // n_sub) + 0.5) / n_sub
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(px / width, py / height), mi.Point2f(0.5, 0.5))
        si = scene.ray_intersect(ray)
        bsdf = si.bsdf(ray)
        delta = si.is_valid() & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta)
        em = si.is_valid() & si.shape.is_emitter()
        d = np.array(delta, dtype=np.float64).reshape(rows, width, n_sub * n_sub).mean(axis=2)
        e = np.array(em, dtype=np.float64).reshape(rows, width, n_sub * n_sub).mean(axis=2)
        spec[y0:y0 + rows] = d
        emis[y0:y0 + rows] = e
    return spec, emis


def render_half(mi, dr, scene, spp, chunk, seed_base, label):
    """Sum of chunked renders (each its own seed) = one render of `spp` samples per pixel."""
    acc = None
    done = 0
    secs = 0.0
    cpu = 0.0
    k = 0
    while done < spp:
        n = min(chunk, spp - done)
        t, c, img = mb._render(mi, dr, scene, n, seed_base + k)
        img = img.astype(np.float64)[:, :, :3]
        acc = img * n if acc is None else acc + img * n
        done += n
        secs += t
        cpu += c
        k += 1
        print(f"  {label}: {done}/{spp} spp, {secs:.0f} s", file=sys.stderr, flush=True)
    return acc / spp, secs, cpu


def seed_base(integrator, half):
    return {"path": 0, "ptracer": 50_000_000}[integrator] + {"A": 0, "B": 1_000_000}[half]


def block_means(img, block, weight=None):
    h, w, c = img.shape
    hb, wb = h // block, w // block
    if weight is None:
        weight = np.ones((h, w))
    wgt = weight[:hb * block, :wb * block].reshape(hb, block, wb, block).sum(axis=(1, 3))
    s = (img[:hb * block, :wb * block] * weight[:hb * block, :wb * block, None]).reshape(
        hb, block, wb, block, c).sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        return s / wgt[:, :, None], wgt


def halves_noise(a, b, block, mask=None, min_frac=0.25, floor=1e-4):
    """Relative difference of A's and B's block means, per channel, over compared blocks."""
    ba, wgt = block_means(a, block, mask)
    bb, _ = block_means(b, block, mask)
    mean = (ba + bb) / 2
    ok = (wgt[:, :, None] >= min_frac * block * block) & (mean > floor)
    rel = np.abs(ba - bb) / np.where(ok, mean, 1)
    out = {"blocks_compared_per_channel": [int(ok[:, :, c].sum()) for c in range(3)]}
    out["mean_rel_diff_per_channel"] = [float(rel[:, :, c][ok[:, :, c]].mean()) for c in range(3)]
    out["max_rel_diff_per_channel"] = [float(rel[:, :, c][ok[:, :, c]].max()) for c in range(3)]
    out["median_rel_diff"] = float(np.median(rel[ok]))
    out["p90_rel_diff"] = float(np.percentile(rel[ok], 90))
    out["rms_rel_diff"] = float(np.sqrt(np.mean(rel[ok] ** 2)))
    # the average of two halves has half the standard deviation of their difference
    out["est_rel_error_of_average_rms"] = out["rms_rel_diff"] / 2
    return out


def summary(stats):
    """One readable block: pixel classes, render times, the halves' block-mean noise."""
    print(f"{stats['scene']}: {stats['width']}x{stats['height']}, {stats['triangles']} triangles, "
          f"rule {stats['rule']}; pixels: {stats['pixels_path']} path, "
          f"{stats['pixels_diffuse_integrator']} {stats['rule']['diffuse']}, "
          f"{stats['pixels_masked_out']} masked out")
    for r in stats["renders"]:
        print(f"  {r['integrator']:<8} half {r['half']}: {r['spp']} spp, {r['seconds']:.1f} s")
    for k, v in stats.items():
        if isinstance(v, dict) and "mean_rel_diff_per_channel" in v:
            mean = ", ".join(f"{100 * x:.3f}" for x in v["mean_rel_diff_per_channel"])
            mx = ", ".join(f"{100 * x:.2f}" for x in v["max_rel_diff_per_channel"])
            print(f"  {k}: mean |rel diff| R,G,B = {mean} %, max = {mx} %, median "
                  f"{100 * v.get('median_rel_diff', float('nan')):.3f} % "
                  f"({v['blocks_compared_per_channel'][1]} blocks)")
    if "path_over_ptracer_on_diffuse_pixels" in stats:
        print("  path / ptracer on the diffuse pixels (mean R,G,B): " +
              ", ".join(f"{x:.4f}" for x in stats["path_over_ptracer_on_diffuse_pixels"]))


def write_exr(mi, path, img):
    mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(path)


def write_png_rgb(mi, path, img, exposure=0.0):
    x = np.clip(img * 2.0 ** exposure, 0, None)
    x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    mi.Bitmap(np.ascontiguousarray(np.clip(x * 255 + 0.5, 0, 255).astype(np.uint8))).write(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", help="glTF scene (its file name picks the rule in RULES)")
    ap.add_argument("--work", default="/tmp/bidirlab-ref-work", help="cache for the raw halves")
    ap.add_argument("--out", help="write <name>.exr, <name>-mask.png and <name>.json here")
    ap.add_argument("--path-spp", type=int, default=0)
    ap.add_argument("--ptracer-spp", type=int, default=0)
    ap.add_argument("--chunk", type=int, default=256, help="spp per mi.render call")
    ap.add_argument("--max-depth", type=int, default=-1, help="segments (-1 = unlimited)")
    ap.add_argument("--rr-depth", type=int, default=None, help="Mitsuba default 5")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--subpixel", type=int, default=8, help="N: N×N rays per pixel to classify")
    ap.add_argument("--block", type=int, default=16)
    ap.add_argument("--diffuse", choices=["path", "ptracer"], help="override RULES")
    ap.add_argument("--mask", choices=["none", "delta"], help="override RULES")
    ap.add_argument("--halves", default="A,B")
    ap.add_argument("--preview", type=int, help="just render this many spp with "
                    "--preview-integrator and write --preview-out (PNG + EXR)")
    ap.add_argument("--preview-integrator", default="path")
    ap.add_argument("--preview-out", default="/tmp/preview")
    ap.add_argument("--exposure", type=float, default=0.0, help="PNG display exposure (stops)")
    args = ap.parse_args()

    llvm = mb._setup_llvm_env()
    mi, dr, threads = mb._set_variant(args.variant, args.threads)
    name = scene_name(args.scene)
    rule = dict(RULES.get(name, {"diffuse": "path", "mask": None}))
    if args.diffuse:
        rule["diffuse"] = args.diffuse
    if args.mask:
        rule["mask"] = None if args.mask == "none" else args.mask

    with tempfile.TemporaryDirectory(prefix="mitsuba_ref_") as tmpdir:
        if args.preview:
            scene, info = load(mi, args.scene, tmpdir, args.preview_integrator, args.max_depth, args.rr_depth)
            img, secs, _ = render_half(mi, dr, scene, args.preview, args.chunk, 7, "preview")
            write_exr(mi, args.preview_out + ".exr", img)
            write_png_rgb(mi, args.preview_out + ".png", img, args.exposure)
            print(f"{name}: {info['triangles']} triangles, {args.preview_integrator} {args.preview} spp "
                  f"{secs:.1f} s, mean {img.mean(axis=(0, 1))}, max {img.max():.3g} -> {args.preview_out}.png")
            return

        os.makedirs(args.work, exist_ok=True)
        halves = args.halves.split(",")
        raw = {}
        meta = {}
        for integ, spp in (("path", args.path_spp), ("ptracer", args.ptracer_spp)):
            if spp <= 0:
                continue
            scene = None
            for half in halves:
                stem = os.path.join(args.work, f"{name}_{integ}_{spp}spp_d{args.max_depth}_{half}")
                if os.path.exists(stem + ".json") and os.path.exists(stem + ".exr"):
                    raw[(integ, half)] = np.array(mi.Bitmap(stem + ".exr"), dtype=np.float64)[:, :, :3]
                    meta[(integ, half)] = json.load(open(stem + ".json"))
                    print(f"{name}: cached {stem}", file=sys.stderr)
                    continue
                if scene is None:
                    scene, info = load(mi, args.scene, tmpdir, integ, args.max_depth, args.rr_depth)
                    if args.variant.startswith("llvm"):
                        mb._render(mi, dr, scene, 1, 999_999_999)  # JIT compile, untimed
                load0 = os.getloadavg()[0]
                img, secs, cpu = render_half(mi, dr, scene, spp, args.chunk, seed_base(integ, half),
                                             f"{name} {integ} {half}")
                if not np.isfinite(img).all():
                    raise SystemExit(f"{integ} {half}: non-finite pixels")
                img = img.astype(np.float32).astype(np.float64)  # as cached: re-blends agree bit for bit
                m = {"integrator": integ, "half": half, "spp": spp, "seconds": secs, "cpu_seconds": cpu,
                     "seed_base": seed_base(integ, half), "chunk": args.chunk, "max_depth": args.max_depth,
                     "rr_depth": args.rr_depth if args.rr_depth is not None else 5,
                     "variant": args.variant, "threads": threads, "load_average_at_start": load0,
                     "mitsuba": mi.__version__, "drjit": dr.__version__}
                write_exr(mi, stem + ".exr", img)
                json.dump(m, open(stem + ".json", "w"), indent=1)
                raw[(integ, half)], meta[(integ, half)] = img, m

        scene, info = load(mi, args.scene, tmpdir, "path", args.max_depth, args.rr_depth)
        w, h = info["width"], info["height"]
        spec, emis = classify(mi, dr, scene, w, h, args.subpixel)
        use_path = (spec > 0) | (emis > 0)
        if rule["mask"] == "delta":
            mask = spec == 0
        else:
            mask = np.ones((h, w), dtype=bool)

        def blend(half):
            d = raw.get((rule["diffuse"], half))
            p = raw.get(("path", half))
            if d is None:
                raise SystemExit(f"no {rule['diffuse']} render for half {half}")
            if use_path.any() and p is None:
                raise SystemExit(f"{int(use_path.sum())} pixels need path, but --path-spp is 0")
            out = d.copy()
            if use_path.any():
                out[use_path] = p[use_path]
            return out

        imgs = {hf: blend(hf) for hf in halves}
        ref = sum(imgs.values()) / len(imgs)
        stats = {
            "scene": name, "gltf": os.path.abspath(args.scene), "width": w, "height": h,
            "triangles": info["triangles"], "rule": rule, "subpixel_rays": args.subpixel ** 2,
            "pixels_path": int(use_path.sum()), "pixels_diffuse_integrator": int((~use_path).sum()),
            "pixels_specular_first_hit": int((spec > 0).sum()), "pixels_emissive_first_hit": int((emis > 0).sum()),
            "pixels_masked_out": int((~mask).sum()),
            "renders": [meta[k] for k in sorted(meta)],
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "mitsuba": mi.__version__, "drjit": dr.__version__, "variant": args.variant,
            "threads": threads, "drjit_libllvm_path": llvm, "cpu": mb._cpu_name(), "host": platform.node(),
            "max_depth": args.max_depth,
        }
        if len(halves) == 2:
            a, b = imgs[halves[0]], imgs[halves[1]]
            stats["halves_block_noise"] = halves_noise(a, b, args.block, mask.astype(float))
            for integ in ("path", "ptracer"):
                if (integ, halves[0]) in raw and (integ, halves[1]) in raw:
                    stats[f"halves_block_noise_{integ}_alone"] = halves_noise(
                        raw[(integ, halves[0])], raw[(integ, halves[1])], args.block, mask.astype(float))
        if ("path", halves[0]) in raw and ("ptracer", halves[0]) in raw:
            pm = sum(raw[("path", hf)] for hf in halves) / len(halves)
            tm = sum(raw[("ptracer", hf)] for hf in halves) / len(halves)
            sel = ~use_path & mask
            stats["path_over_ptracer_on_diffuse_pixels"] = (pm[sel].mean(axis=0) / tm[sel].mean(axis=0)).tolist()
            stats["path_vs_ptracer_block_diff_diffuse_pixels"] = halves_noise(pm, tm, args.block, sel.astype(float))
        summary(stats)
        with open(os.path.join(args.work, f"{name}-reference.json"), "w") as f:
            json.dump(stats, f, indent=1)
        for hf in halves:
            write_exr(mi, os.path.join(args.work, f"{name}-blend-{hf}.exr"), imgs[hf])
        write_exr(mi, os.path.join(args.work, f"{name}-reference.exr"), ref)
        write_png_rgb(mi, os.path.join(args.work, f"{name}-reference.png"), ref, args.exposure)
        if args.out:
            os.makedirs(args.out, exist_ok=True)
            write_exr(mi, os.path.join(args.out, f"{name}.exr"), ref)
            if rule["mask"]:
                mi.Bitmap(np.where(mask, 255, 0).astype(np.uint8)).write(os.path.join(args.out, f"{name}-mask.png"))
            print(f"wrote {args.out}/{name}.exr" + (f", {name}-mask.png" if rule["mask"] else ""))


if __name__ == "__main__":
    main()

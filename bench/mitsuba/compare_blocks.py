#!/usr/bin/env python3
"""Compare a render with a reference on 16×16 block means, optionally on masked pixels only.

    python3 compare_blocks.py render.exr ../../tests/data/lamp-caustic.exr \
        --mask ../../tests/data/lamp-caustic-mask.png

`bidirlab compare` has no mask; this does the same figures (SCENES.md's RMSE, relMSE,
MAPE) on the mask's white pixels, and the relative difference of block means (the mean
over a block's compared pixels; blocks with under a quarter of their pixels compared, or
a reference mean under --floor, are skipped). Images are read with Mitsuba's Bitmap (EXR, PNG).
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mitsuba_bench as mb  # noqa: E402


def read(mi, path):
    a = np.array(mi.Bitmap(path), dtype=np.float64)
    return a[:, :, :3] if a.ndim == 3 else a


def block_stats(img, ref, mask, block, floor, min_frac=0.25):
    h, w, _ = ref.shape
    hb, wb = h // block, w // block
    m = mask[:hb * block, :wb * block].astype(np.float64)
    cnt = m.reshape(hb, block, wb, block).sum(axis=(1, 3))

    def bm(x):
        s = (x[:hb * block, :wb * block] * m[:, :, None]).reshape(hb, block, wb, block, 3).sum(axis=(1, 3))
        with np.errstate(invalid="ignore", divide="ignore"):
            return s / cnt[:, :, None]

    bi, br = bm(img), bm(ref)
    ok = (cnt[:, :, None] >= min_frac * block * block) & (br > floor)
    rel = np.where(ok, (bi - br) / np.where(ok, br, 1), np.nan)
    return rel, ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("image")
    ap.add_argument("reference")
    ap.add_argument("--mask", help="PNG, white = compare")
    ap.add_argument("--block", type=int, default=16)
    ap.add_argument("--floor", type=float, default=1e-4, help="skip blocks whose reference mean is below")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--map", action="store_true", help="print the block map of the green channel (%)")
    args = ap.parse_args()
    mb._setup_llvm_env()
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    img, ref = read(mi, args.image), read(mi, args.reference)
    if img.shape != ref.shape:
        sys.exit(f"shape mismatch {img.shape} vs {ref.shape}")
    mask = np.ones(ref.shape[:2], dtype=bool)
    if args.mask:
        mk = read(mi, args.mask)
        mask = (mk if mk.ndim == 2 else mk[:, :, 0]) > 0.5
    sel = mask
    d = img[sel] - ref[sel]
    out = {
        "image": args.image, "reference": args.reference, "mask": args.mask,
        "pixels_compared": int(sel.sum()), "pixels": int(sel.size),
        "rmse": float(np.sqrt(np.mean(d ** 2))),
        "relmse": float(np.mean(d ** 2 / (ref[sel] ** 2 + 0.01))),
        "mape": float(np.mean(np.abs(d[ref[sel] > 0]) / ref[sel][ref[sel] > 0])),
        "mean_ratio_rgb": (img[sel].mean(axis=0) / ref[sel].mean(axis=0)).tolist(),
    }
    rel, ok = block_stats(img, ref, mask, args.block, args.floor)
    out["blocks_compared_per_channel"] = [int(ok[:, :, c].sum()) for c in range(3)]
    out["block_mean_abs_rel_diff_rgb"] = [float(np.nanmean(np.abs(rel[:, :, c]))) for c in range(3)]
    out["block_max_abs_rel_diff_rgb"] = [float(np.nanmax(np.abs(rel[:, :, c]))) for c in range(3)]
    out["block_mean_signed_rel_diff_rgb"] = [float(np.nanmean(rel[:, :, c])) for c in range(3)]
    out["block_median_abs_rel_diff"] = float(np.nanmedian(np.abs(rel)))
    print(f"{os.path.basename(args.image)} vs {os.path.basename(args.reference)}"
          + (f" on {out['pixels_compared']}/{out['pixels']} masked pixels" if args.mask else ""))
    print(f"  RMSE {out['rmse']:.5g}  relMSE {out['relmse']:.5g}  MAPE {out['mape']:.5g}  "
          f"mean ratio R,G,B {', '.join(f'{x:.4f}' for x in out['mean_ratio_rgb'])}")
    print(f"  {args.block}x{args.block} block means ({out['blocks_compared_per_channel'][1]} blocks): "
          f"mean |rel diff| R,G,B {', '.join(f'{100 * x:.3f}' for x in out['block_mean_abs_rel_diff_rgb'])} %, "
          f"median {100 * out['block_median_abs_rel_diff']:.3f} %, "
          f"max {', '.join(f'{100 * x:.2f}' for x in out['block_max_abs_rel_diff_rgb'])} %, "
          f"mean signed {', '.join(f'{100 * x:+.3f}' for x in out['block_mean_signed_rel_diff_rgb'])} %")
    if args.map:
        np.set_printoptions(linewidth=250, precision=1, suppress=True)
        print(np.round(100 * rel[:, :, 1], 1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Read SmallVCM's float output and bidirlab's EXR, and compare them on block means.

SmallVCM writes .pfm here only with the local additions described in README.md (upstream
has .bmp and .hdr only). Its .hdr is read too, with the caveat that RGBE truncates the
mantissa (values come out about 0.2% low on average).

    python3 images.py compare smallvcm.pfm bidirlab.exr [--block 16]
    python3 images.py convert smallvcm.pfm out.exr     # then: bidirlab compare out.exr ref.exr
    python3 images.py convert smallvcm.pfm out.png [--exposure 0]
    python3 images.py stats image.(pfm|hdr|exr)

Images are float arrays [height, width, 3], row 0 at the top. Python 3 and numpy only
(the EXR reader covers what bidirlab writes: scanline or tiled, uncompressed, RLE, ZIPS or
ZIP, HALF or FLOAT channels).
"""

import argparse
import struct
import sys
import zlib

import numpy as np


# ---------------------------------------------------------------------------
# PFM and Radiance HDR

def read_pfm(path):
    with open(path, "rb") as fh:
        data = fh.read()
    # Header: three whitespace-separated tokens, then one whitespace byte, then data.
    tokens, pos = [], 0
    while len(tokens) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos].decode("ascii"))
    pos += 1
    kind, w, h, scale = tokens[0], int(tokens[1]), int(tokens[2]), float(tokens[3])
    channels = {"PF": 3, "Pf": 1}[kind]
    dtype = "<f4" if scale < 0 else ">f4"
    img = np.frombuffer(data, dtype=dtype, count=w * h * channels, offset=pos)
    img = img.reshape(h, w, channels)[::-1].astype(np.float32)  # PFM rows go bottom-up
    if channels == 1:
        img = np.repeat(img, 3, axis=2)
    return img


def read_hdr(path):
    """Radiance RGBE with flat (not run-length encoded) scanlines, as SmallVCM writes."""
    with open(path, "rb") as fh:
        data = fh.read()
    pos = 0
    while True:
        end = data.index(b"\n", pos)
        line = data[pos:end]
        pos = end + 1
        if line.startswith(b"-Y ") or line.startswith(b"+Y "):
            parts = line.split()
            h, w = int(parts[1]), int(parts[3])
            flip = parts[0] == b"+Y"
            break
    rgbe = np.frombuffer(data, dtype=np.uint8, count=w * h * 4, offset=pos).reshape(h, w, 4)
    e = rgbe[..., 3].astype(np.int32)
    # Decode the RGBE byte value itself (no half-step rounding): SmallVCM's encoder
    # truncates, so this reads the value it stored, biased low by up to one mantissa step.
    scale = np.where(e > 0, np.ldexp(1.0, e - (128 + 8)), 0.0)
    img = (rgbe[..., :3].astype(np.float64) * scale[..., None]).astype(np.float32)
    return img[::-1] if flip else img


# ---------------------------------------------------------------------------
# OpenEXR

def _attrs(data):
    pos, attrs = 8, {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        pos = end + 1
        end = data.index(b"\0", pos)
        typ = data[pos:end].decode()
        pos = end + 1
        (size,) = struct.unpack_from("<i", data, pos)
        pos += 4
        attrs[name] = (typ, data[pos:pos + size])
        pos += size
    return attrs, pos + 1


def _channels(raw):
    chans, pos = [], 0
    while raw[pos] != 0:
        end = raw.index(b"\0", pos)
        name = raw[pos:end].decode()
        # pixel type (int), pLinear + 3 reserved bytes, x and y sampling (ints)
        ptype, _, xs, ys = struct.unpack_from("<i4sii", raw, end + 1)
        if (xs, ys) != (1, 1):
            raise ValueError("subsampled EXR channels are not supported")
        chans.append((name, ptype))
        pos = end + 17
    return sorted(chans)  # EXR stores channels in name order


def _undo_predictor(raw):
    b = np.frombuffer(raw, dtype=np.uint8).astype(np.int32)
    b = (np.cumsum(np.concatenate([b[:1], b[1:] - 128])) & 0xFF).astype(np.uint8)
    half = (len(b) + 1) // 2
    out = np.empty(len(b), dtype=np.uint8)
    out[0::2], out[1::2] = b[:half], b[half:]
    return out.tobytes()


def _rle_decode(raw):
    out, i = bytearray(), 0
    while i < len(raw):
        n = struct.unpack_from("b", raw, i)[0]
        i += 1
        if n < 0:
            out += raw[i:i - n]
            i -= n
        else:
            out += raw[i:i + 1] * (n + 1)
            i += 1
    return bytes(out)


def _decompress(raw, comp, expected):
    if comp == 0 or len(raw) == expected:
        return raw
    if comp == 1:
        return _undo_predictor(_rle_decode(raw))
    if comp in (2, 3):
        return _undo_predictor(zlib.decompress(raw))
    raise ValueError(f"EXR compression {comp} is not supported")


def read_exr(path):
    with open(path, "rb") as fh:
        data = fh.read()
    if data[:4] != b"\x76\x2f\x31\x01":
        raise ValueError(f"{path}: not an OpenEXR file")
    attrs, pos = _attrs(data)
    chans = _channels(attrs["channels"][1])
    comp = attrs["compression"][1][0]
    x0, y0, x1, y1 = struct.unpack("<iiii", attrs["dataWindow"][1])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    sizes = {1: 2, 2: 4}
    dtypes = {1: "<f2", 2: "<f4"}
    for _, t in chans:
        if t not in sizes:
            raise ValueError("UINT EXR channels are not supported")
    planes = {name: np.zeros((h, w), dtype=np.float32) for name, _ in chans}

    def put_block(block, bx, by, bw, bh):
        off = 0
        for row in range(bh):
            for name, t in chans:
                n = bw * sizes[t]
                vals = np.frombuffer(block, dtype=dtypes[t], count=bw, offset=off)
                planes[name][by + row, bx:bx + bw] = vals
                off += n

    row_bytes = sum(sizes[t] for _, t in chans) * w
    if "tiles" in attrs:
        tw, th, mode = struct.unpack("<IIB", attrs["tiles"][1])
        if mode & 0x0F != 0:
            raise ValueError("EXR mipmaps are not supported")
        ntiles = ((w + tw - 1) // tw) * ((h + th - 1) // th)
        offsets = struct.unpack_from(f"<{ntiles}Q", data, pos)
        for off in offsets:
            tx, ty, _, _, size = struct.unpack_from("<iiiii", data, off)
            bx, by = tx * tw, ty * th
            bw, bh = min(tw, w - bx), min(th, h - by)
            expected = bh * bw * sum(sizes[t] for _, t in chans)
            block = _decompress(data[off + 20:off + 20 + size], comp, expected)
            put_block(block, bx, by, bw, bh)
    else:
        lines = {0: 1, 1: 1, 2: 1, 3: 16}[comp]
        nchunks = (h + lines - 1) // lines
        offsets = struct.unpack_from(f"<{nchunks}Q", data, pos)
        for off in offsets:
            y, size = struct.unpack_from("<ii", data, off)
            bh = min(lines, y1 + 1 - y)
            block = _decompress(data[off + 8:off + 8 + size], comp, bh * row_bytes)
            put_block(block, 0, y - y0, w, bh)
    names = [n for n, _ in chans]
    pick = [n for n in ("R", "G", "B") if n in names]
    if len(pick) != 3:
        raise ValueError(f"{path}: needs R, G, B channels, has {names}")
    return np.stack([planes[n] for n in pick], axis=2)


def write_exr(path, img):
    """Uncompressed scanline float32 RGB EXR."""
    img = np.ascontiguousarray(img, dtype="<f4")
    h, w, _ = img.shape

    def attr(name, typ, payload):
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(payload)) + payload

    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iBBBBii", 2, 0, 0, 0, 0, 1, 1)
                      for c in "BGR") + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = (b"\x76\x2f\x31\x01" + struct.pack("<i", 2)
              + attr("channels", "chlist", chlist)
              + attr("compression", "compression", b"\0")
              + attr("dataWindow", "box2i", box)
              + attr("displayWindow", "box2i", box)
              + attr("lineOrder", "lineOrder", b"\0")
              + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0, 0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1.0))
              + b"\0")
    line_size = w * 3 * 4
    table_end = len(header) + 8 * h
    offsets = [table_end + y * (8 + line_size) for y in range(h)]
    out = bytearray(header + struct.pack(f"<{h}Q", *offsets))
    for y in range(h):
        out += struct.pack("<ii", y, line_size)
        for c in (2, 1, 0):  # B, G, R
            out += img[y, :, c].tobytes()
    with open(path, "wb") as fh:
        fh.write(out)


def write_png(path, img, exposure=0.0):
    """Display copy: exposure in stops, sRGB curve, clamped, 8-bit RGB."""
    v = np.clip(img * 2.0 ** exposure, 0.0, 1.0)
    v = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)
    rgb = (v * 255 + 0.5).astype(np.uint8)
    h, w, _ = rgb.shape
    raw = b"".join(b"\0" + rgb[y].tobytes() for y in range(h))

    def chunk(tag, payload):
        return (struct.pack(">I", len(payload)) + tag + payload
                + struct.pack(">I", zlib.crc32(tag + payload) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    with open(path, "wb") as fh:
        fh.write(png)


def read_image(path):
    low = path.lower()
    if low.endswith(".pfm"):
        return read_pfm(path)
    if low.endswith(".hdr"):
        return read_hdr(path)
    if low.endswith(".exr"):
        return read_exr(path)
    raise ValueError(f"{path}: unknown image type")


# ---------------------------------------------------------------------------
# Comparison

def block_means(img, block):
    h, w, c = img.shape
    return img[:h - h % block, :w - w % block].reshape(
        h // block, block, w // block, block, c).mean(axis=(1, 3))


def compare(a, b, block, mask_frac=0.0):
    """Block means of a against b: ratio of image means, and per block the relative
    difference of luminance-like channel sums."""
    out = {"mean_a": a.mean(axis=(0, 1)).tolist(), "mean_b": b.mean(axis=(0, 1)).tolist()}
    out["ratio"] = (a.mean(axis=(0, 1)) / b.mean(axis=(0, 1))).tolist()
    ba, bb = block_means(a, block), block_means(b, block)
    sa, sb = ba.sum(axis=2), bb.sum(axis=2)
    keep = sb > mask_frac * sb.max()
    rel = (sa - sb) / np.maximum(sb, 1e-12)
    out["blocks"] = int(keep.sum())
    out["block_rel_mean"] = float(rel[keep].mean())
    out["block_rel_abs_median"] = float(np.median(np.abs(rel[keep])))
    out["block_rel_abs_p90"] = float(np.percentile(np.abs(rel[keep]), 90))
    out["block_rel_abs_max"] = float(np.abs(rel[keep]).max())
    worst = np.unravel_index(np.argmax(np.where(keep, np.abs(rel), -1)), rel.shape)
    out["worst_block_row_col"] = [int(worst[0]), int(worst[1])]
    per_channel = (ba - bb) / np.maximum(bb, 1e-12)
    out["block_rel_abs_median_rgb"] = [float(np.median(np.abs(per_channel[..., c][keep])))
                                       for c in range(3)]
    return out, rel


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compare", help="block means of IMAGE against REFERENCE")
    c.add_argument("image")
    c.add_argument("reference")
    c.add_argument("--block", type=int, default=16)
    c.add_argument("--min-frac", type=float, default=0.002,
                   help="ignore blocks darker than this fraction of the brightest")
    c.add_argument("--map", action="store_true", help="print the per-block table (percent)")
    t = sub.add_parser("convert", help="write an image as uncompressed float EXR or PNG")
    t.add_argument("image")
    t.add_argument("output", help=".exr (float32) or .png (display copy)")
    t.add_argument("--exposure", type=float, default=0.0, help="stops, for PNG output")
    s = sub.add_parser("stats", help="size, mean and range of an image")
    s.add_argument("image")
    args = ap.parse_args()

    if args.cmd == "compare":
        a, b = read_image(args.image), read_image(args.reference)
        if a.shape != b.shape:
            sys.exit(f"sizes differ: {a.shape} vs {b.shape}")
        res, rel = compare(a, b, args.block, args.min_frac)
        for k, v in res.items():
            print(f"{k:28s} {v}")
        if args.map:
            for row in rel:
                print(" ".join(f"{100 * v:+5.1f}" for v in row))
    elif args.cmd == "convert":
        img = read_image(args.image)
        if args.output.lower().endswith(".png"):
            write_png(args.output, img, args.exposure)
        else:
            write_exr(args.output, img)
    else:
        img = read_image(args.image)
        print(f"{img.shape[1]}x{img.shape[0]} mean {img.mean(axis=(0, 1)).tolist()} "
              f"min {float(img.min())} max {float(img.max())} "
              f"finite {bool(np.isfinite(img).all())}")


if __name__ == "__main__":
    main()

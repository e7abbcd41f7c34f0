#!/usr/bin/env python3
"""Time Mitsuba 3's `path` integrator on bidirlab's glTF reference scenes.

The glTF file is converted with plain Python + numpy (no glTF library) into a
Mitsuba scene dict, following the conventions in /work/shared/reference/README.md
and /work/shared/SCENES.md:

  * metallic=0, roughness=1      -> twosided(diffuse), reflectance = baseColor
  * metallic=1, roughness=0      -> conductor, material=none, specular_reflectance = baseColor
  * metallic=1, 0<roughness<1    -> roughconductor ggx, alpha = roughness^2, material=none
  * KHR_materials_transmission=1 -> dielectric, int_ior = KHR_materials_ior (1.5), ext_ior = 1.0
  * emissive                     -> area emitter, radiance = emissiveFactor * emissiveStrength,
                                    one-sided along the CCW face normal (Mitsuba's own
                                    convention for triangle meshes)
  * camera: first camera node, yfov -> fov with fov_axis=y, looks down local -Z,
    box filter, resolution from extras.resolution (else 256x256)
  * all meshes are flat-shaded (face_normals=True), as the reference scenes are.

Each glTF primitive is written (after baking its node's world transform) as a
binary PLY into a temporary directory, exactly like the reference images were made.

Examples
  python3 mitsuba_bench.py /work/shared/reference/cornell-box.gltf --check
  python3 mitsuba_bench.py /work/shared/reference/cornell-box.gltf \
      --variants scalar_rgb,llvm_ad_rgb --spp scalar_rgb=64,llvm_ad_rgb=256 \
      --repeats 3 --json results.json
"""

import argparse
import base64
import datetime
import glob
import json
import math
import os
import platform
import statistics
import struct
import sys
import tempfile
import time

import numpy as np

# --------------------------------------------------------------------------------------
# glTF parsing (plain json + numpy)
# --------------------------------------------------------------------------------------

_COMPONENT_DTYPE = {
    5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
    5125: np.uint32, 5126: np.float32,
}
_TYPE_COUNT = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _load_buffers(gltf, base_dir):
    out = []
    for buf in gltf.get("buffers", []):
        uri = buf.get("uri")
        if uri is None:
            raise ValueError("GLB binary chunks are not supported (only .gltf with data URIs / files)")
        if uri.startswith("data:"):
            header, payload = uri.split(",", 1)
            if not header.endswith(";base64"):
                raise ValueError("only base64 data URIs are supported")
            data = base64.b64decode(payload)
        else:
            with open(os.path.join(base_dir, uri), "rb") as f:
                data = f.read()
        out.append(data)
    return out


def _read_accessor(gltf, buffers, index):
    acc = gltf["accessors"][index]
    dtype = np.dtype(_COMPONENT_DTYPE[acc["componentType"]]).newbyteorder("<")
    ncomp = _TYPE_COUNT[acc["type"]]
    count = acc["count"]
    if "bufferView" not in acc:  # all zeros (sparse accessors not supported)
        return np.zeros((count, ncomp), dtype=dtype)
    if "sparse" in acc:
        raise ValueError("sparse accessors are not supported")
    view = gltf["bufferViews"][acc["bufferView"]]
    data = buffers[view["buffer"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    elem_size = dtype.itemsize * ncomp
    stride = view.get("byteStride", elem_size) or elem_size
    if stride == elem_size:
        arr = np.frombuffer(data, dtype=dtype, count=count * ncomp, offset=start)
        arr = arr.reshape(count, ncomp)
    else:
        rows = [np.frombuffer(data, dtype=dtype, count=ncomp, offset=start + i * stride)
                for i in range(count)]
        arr = np.stack(rows)
    return arr.copy()


def _quat_to_mat3(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ], dtype=np.float64)


def _node_local_matrix(node):
    if "matrix" in node:
        # glTF stores matrices column-major
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(node.get("translation", [0, 0, 0]), dtype=np.float64)
    q = np.array(node.get("rotation", [0, 0, 0, 1]), dtype=np.float64)
    s = np.array(node.get("scale", [1, 1, 1]), dtype=np.float64)
    q = q / np.linalg.norm(q)
    m = np.eye(4)
    m[:3, :3] = _quat_to_mat3(q) @ np.diag(s)
    m[:3, 3] = t
    return m


def _walk_nodes(gltf):
    """Yield (node_index, node, world_matrix) for every node of the default scene."""
    scene_idx = gltf.get("scene", 0)
    if "scenes" in gltf and gltf["scenes"]:
        roots = gltf["scenes"][scene_idx].get("nodes", [])
    else:
        children = {c for n in gltf.get("nodes", []) for c in n.get("children", [])}
        roots = [i for i in range(len(gltf.get("nodes", []))) if i not in children]
    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        idx, parent = stack.pop()
        node = gltf["nodes"][idx]
        world = parent @ _node_local_matrix(node)
        yield idx, node, world
        for c in reversed(node.get("children", [])):
            stack.append((c, world))


def _material_info(gltf, mat_index):
    if mat_index is None:
        mat = {}
    else:
        mat = gltf["materials"][mat_index]
    pbr = mat.get("pbrMetallicRoughness", {})
    ext = mat.get("extensions", {})
    if "baseColorTexture" in pbr or "emissiveTexture" in mat:
        raise ValueError(f"material {mat.get('name')!r}: textures are not supported by this converter")
    base = [float(c) for c in pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]]
    metallic = float(pbr.get("metallicFactor", 1.0))
    roughness = float(pbr.get("roughnessFactor", 1.0))
    transmission = float(ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0.0))
    ior = float(ext.get("KHR_materials_ior", {}).get("ior", 1.5))
    strength = float(ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0))
    emission = [float(c) * strength for c in mat.get("emissiveFactor", [0, 0, 0])]
    return dict(name=mat.get("name", f"material{mat_index}"), base=base, metallic=metallic,
                roughness=roughness, transmission=transmission, ior=ior, emission=emission)


def _rgb(v):
    return {"type": "rgb", "value": [float(c) for c in v]}


def _bsdf_for(info):
    m, r, t = info["metallic"], info["roughness"], info["transmission"]
    if t >= 1.0 and r == 0.0:
        return {"type": "dielectric", "int_ior": info["ior"], "ext_ior": 1.0}
    if t == 0.0 and m == 0.0 and r == 1.0:
        return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _rgb(info["base"])}}
    # SCENES.md: opaque surfaces reflect on both sides. Mitsuba's conductors are one-sided
    # (black from behind), so they are wrapped in `twosided` like the Lambertian; the
    # shared reference scenes never show a conductor's back, so their images are unchanged.
    if t == 0.0 and m == 1.0 and r == 0.0:
        return {"type": "twosided", "bsdf": {"type": "conductor", "material": "none",
                                             "specular_reflectance": _rgb(info["base"])}}
    if t == 0.0 and m == 1.0 and 0.0 < r < 1.0:
        return {"type": "twosided", "bsdf": {"type": "roughconductor", "material": "none",
                                             "distribution": "ggx", "alpha": r * r,
                                             "specular_reflectance": _rgb(info["base"])}}
    raise ValueError(f"material {info['name']!r}: metallic={m} roughness={r} transmission={t} "
                     "has no mapping in SCENES.md's table that this converter implements")


def _write_ply(path, positions, faces):
    positions = np.ascontiguousarray(positions, dtype="<f4")
    faces = np.ascontiguousarray(faces, dtype="<u4")
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(positions)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(faces)}\n"
              "property list uchar uint vertex_indices\nend_header\n")
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<u4", (3,))])
    rec["n"] = 3
    rec["i"] = faces
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(positions.tobytes())
        f.write(rec.tobytes())


def gltf_to_mitsuba_dict(path, tmpdir, max_depth=8, spp=16, resolution=None, seed=0, rr_depth=None,
                         integrator="path"):
    """Return (scene_dict, info) for the glTF file at `path`."""
    with open(path, "r") as f:
        gltf = json.load(f)
    buffers = _load_buffers(gltf, os.path.dirname(os.path.abspath(path)))

    if resolution is None:
        resolution = gltf.get("extras", {}).get("resolution", [256, 256])
    width, height = int(resolution[0]), int(resolution[1])

    scene = {"type": "scene"}
    camera = None
    n_tris = 0
    n_shapes = 0
    for idx, node, world in _walk_nodes(gltf):
        if "camera" in node and camera is None:
            camera = (gltf["cameras"][node["camera"]], world, node.get("name", f"node{idx}"))
        light_ref = node.get("extensions", {}).get("KHR_lights_punctual")
        if light_ref is not None:
            light = gltf["extensions"]["KHR_lights_punctual"]["lights"][light_ref["light"]]
            col = np.array(light.get("color", [1, 1, 1])) * light.get("intensity", 1.0)
            pos = world[:3, 3]
            direction = -world[:3, 2] / np.linalg.norm(world[:3, 2])
            if light["type"] == "point":
                scene[f"light_{idx}"] = {"type": "point", "position": pos.tolist(), "intensity": _rgb(col)}
            elif light["type"] == "directional":
                scene[f"light_{idx}"] = {"type": "directional", "direction": direction.tolist(),
                                         "irradiance": _rgb(col)}
            else:
                raise ValueError("spot lights: Mitsuba's falloff differs from glTF's; not supported")
        if "mesh" not in node:
            continue
        mesh = gltf["meshes"][node["mesh"]]
        identity = np.array_equal(world, np.eye(4))
        flip = np.linalg.det(world[:3, :3]) < 0
        for pi, prim in enumerate(mesh["primitives"]):
            if prim.get("mode", 4) != 4:
                raise ValueError("only triangle primitives (mode 4) are supported")
            pos = _read_accessor(gltf, buffers, prim["attributes"]["POSITION"]).astype(np.float32)
            if "indices" in prim:
                faces = _read_accessor(gltf, buffers, prim["indices"]).reshape(-1, 3).astype(np.uint32)
            else:
                faces = np.arange(len(pos), dtype=np.uint32).reshape(-1, 3)
            if not identity:  # bake the world transform (keeps identity meshes bit for bit)
                p = np.c_[pos.astype(np.float64), np.ones(len(pos))] @ world.T
                pos = (p[:, :3] / p[:, 3:4]).astype(np.float32)
            if flip:  # glTF: negative determinant reverses the front face; keep it in world space
                faces = faces[:, [0, 2, 1]]
            name = f"{node.get('name', 'node')}_{idx}_{pi}"
            ply = os.path.join(tmpdir, f"{name}.ply")
            _write_ply(ply, pos, faces)
            info = _material_info(gltf, prim.get("material"))
            emitting = any(c > 0 for c in info["emission"])
            if emitting:
                # emitter's reflectance: its base colour (black for the reference lights)
                bsdf = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _rgb(info["base"])}}
            else:
                bsdf = _bsdf_for(info)
            shape = {"type": "ply", "filename": ply, "face_normals": True, "bsdf": bsdf}
            if emitting:
                shape["emitter"] = {"type": "area", "radiance": _rgb(info["emission"])}
            scene[name] = shape
            n_tris += len(faces)
            n_shapes += 1

    if camera is None:
        raise ValueError("scene has no camera node (the auto-framing camera of SCENES.md "
                         "is not implemented here)")
    cam, cworld, cname = camera
    if cam.get("type") != "perspective":
        raise ValueError("only perspective cameras are supported")
    persp = cam["perspective"]
    origin = cworld[:3, 3]
    forward = -cworld[:3, 2]
    up = cworld[:3, 1]
    import mitsuba as mi
    to_world = mi.ScalarTransform4f().look_at(origin=origin.tolist(),
                                              target=(origin + forward).tolist(),
                                              up=up.tolist())
    scene["sensor"] = {
        "type": "perspective",
        "fov": math.degrees(persp["yfov"]),
        "fov_axis": "y",
        "near_clip": float(persp.get("znear", 0.01)),
        "far_clip": float(persp.get("zfar", 1e4)),
        "to_world": to_world,
        "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
        "film": {"type": "hdrfilm", "width": width, "height": height,
                 "rfilter": {"type": "box"}, "pixel_format": "rgb"},
    }
    scene["integrator"] = {"type": integrator, "max_depth": int(max_depth)}
    if rr_depth is not None:  # Mitsuba's default is 5 (Russian roulette from the 5th segment)
        scene["integrator"]["rr_depth"] = int(rr_depth)
    return scene, dict(width=width, height=height, triangles=n_tris, shapes=n_shapes, camera=cname)


# --------------------------------------------------------------------------------------
# Mitsuba setup
# --------------------------------------------------------------------------------------

def _setup_llvm_env():
    """Dr.Jit's LLVM backend crashes with LLVM 15; point it at LLVM 19 if not set."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for pat in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19*",
                "/usr/lib/llvm-19/lib/libLLVM*.so*"):
        hits = sorted(glob.glob(pat))
        if hits:
            os.environ["DRJIT_LIBLLVM_PATH"] = hits[0]
            return hits[0]
    return None


def _set_variant(variant, threads):
    import mitsuba as mi
    mi.set_variant(variant)
    import drjit as dr
    if threads:
        dr.set_thread_count(int(threads))  # drjit >= 1.0 name; applies to scalar and llvm
    return mi, dr, dr.thread_count()


def _render(mi, dr, scene, spp, seed):
    t0, c0 = time.perf_counter(), time.process_time()
    img = mi.render(scene, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    arr = np.array(img)
    return time.perf_counter() - t0, time.process_time() - c0, arr


# --------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------

def _parse_spp(text, variants):
    out = {}
    if "=" in text:
        for part in text.split(","):
            k, v = part.split("=")
            out[k.strip()] = int(v)
        missing = [v for v in variants if v not in out]
        if missing:
            raise SystemExit(f"--spp has no entry for {missing}")
    else:
        out = {v: int(text) for v in variants}
    return out


def block_means(img, block):
    h, w, c = img.shape
    hb, wb = h // block, w // block
    return img[:hb * block, :wb * block].reshape(hb, block, wb, block, c).mean(axis=(1, 3))


def run_check(args, tmpdir):
    ref_path = args.reference or os.path.splitext(args.scene)[0] + ".exr"
    variant = args.check_variant
    mi, dr, threads = _set_variant(variant, args.threads)
    scene_dict, info = gltf_to_mitsuba_dict(args.scene, tmpdir, max_depth=-1, spp=args.check_spp,
                                             rr_depth=args.rr_depth)
    scene = mi.load_dict(scene_dict)
    if variant.startswith("llvm"):
        _render(mi, dr, scene, 1, 12345)  # compile
    secs, cpu, img = _render(mi, dr, scene, args.check_spp, 1)
    ref = np.array(mi.Bitmap(ref_path), dtype=np.float64)[:, :, :3]
    img = img.astype(np.float64)[:, :, :3]
    if img.shape != ref.shape:
        raise SystemExit(f"shape mismatch: render {img.shape} vs reference {ref.shape}")
    b, rb = block_means(img, args.block), block_means(ref, args.block)
    ok = rb > 1e-6
    rel = (b[ok] - rb[ok]) / rb[ok]
    res = {
        "variant": variant, "spp": args.check_spp, "max_depth": -1, "seconds": secs,
        "reference": ref_path, "block": args.block, "blocks_compared": int(ok.sum()),
        "mean_abs_rel_diff_block": float(np.mean(np.abs(rel))),
        "max_abs_rel_diff_block": float(np.max(np.abs(rel))),
        "mean_signed_rel_diff_block": float(np.mean(rel)),
        "image_mean_ratio_rgb": (img.mean(axis=(0, 1)) / ref.mean(axis=(0, 1))).tolist(),
        "relMSE_pixels": float(np.mean((img - ref) ** 2 / (ref ** 2 + 0.01))),
        "finite": bool(np.isfinite(img).all()),
    }
    if args.save_check:
        mi.Bitmap(img.astype(np.float32)).write(args.save_check)
    print(f"--check  {variant}, max_depth=-1, {args.check_spp} spp, {secs:.1f} s, vs {ref_path}")
    print(f"  {args.block}x{args.block}-pixel block means ({res['blocks_compared']} block-channels): "
          f"mean |rel diff| = {100 * res['mean_abs_rel_diff_block']:.3f}%, "
          f"max = {100 * res['max_abs_rel_diff_block']:.3f}%, "
          f"mean signed = {100 * res['mean_signed_rel_diff_block']:+.3f}%")
    print("  whole-image mean ratio (R,G,B) = " +
          ", ".join(f"{x:.4f}" for x in res["image_mean_ratio_rgb"]) +
          f";  pixel relMSE = {res['relMSE_pixels']:.3e}")
    return res


class Timed:
    """One variant's scene, loaded (and, for llvm, its kernels compiled by an untimed render),
    ready to be timed one render at a time."""

    def __init__(self, args, tmpdir, variant, spp):
        self.variant, self.spp = variant, spp
        self.mi, self.dr, self.threads = _set_variant(variant, args.threads)
        scene_dict, self.info = gltf_to_mitsuba_dict(args.scene, tmpdir, max_depth=args.max_depth, spp=spp,
                                                  rr_depth=args.rr_depth, integrator=args.integrator)
        t0 = time.perf_counter()
        self.scene = self.mi.load_dict(scene_dict)
        self.load_s = time.perf_counter() - t0
        self.warm = None
        if variant.startswith("llvm") or args.warmup:
            ws, wc, _ = _render(self.mi, self.dr, self.scene, spp, 1000)  # includes JIT tracing + compilation
            self.warm = {"seconds": ws, "cpu_seconds": wc, "spp": spp}
        self.runs = []

    def run(self, seed):
        """One timed render (Mitsuba keeps one active variant: switch to ours first)."""
        self.mi.set_variant(self.variant)
        secs, cpu, img = _render(self.mi, self.dr, self.scene, self.spp, seed)
        if not np.isfinite(img).all():
            print(f"warning: {self.variant} run {seed} produced non-finite pixels", file=sys.stderr)
        run = {"seconds": secs, "cpu_seconds": cpu,
               "samples_per_second": self.info["width"] * self.info["height"] * self.spp / secs}
        self.runs.append(run)
        print(f"  {self.variant} run {seed}: {secs:.3f} s (cpu {cpu:.2f} s)", file=sys.stderr)
        return run

    def result(self, args):
        med = statistics.median(x["seconds"] for x in self.runs)
        med_cpu = statistics.median(x["cpu_seconds"] for x in self.runs)
        n = self.info["width"] * self.info["height"] * self.spp
        warm = self.warm
        if warm:  # what the first render costs on top of a warm one (JIT tracing + compile)
            warm["overhead_seconds"] = warm["seconds"] - med
        return {
            "variant": self.variant, "spp": self.spp, "max_depth": args.max_depth, "threads": self.threads,
            "rr_depth": args.rr_depth if args.rr_depth is not None else 5,
            "width": self.info["width"], "height": self.info["height"], "load_seconds": self.load_s,
            "warmup": warm, "runs": self.runs, "median_seconds": med, "median_cpu_seconds": med_cpu,
            "samples_per_second": n / med, "samples_per_cpu_second": n / med / self.threads,
            "samples_per_measured_cpu_second": n / med_cpu if med_cpu > 0 else None,
        }


def prepare(args, tmpdir):
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    spp_map = _parse_spp(args.spp, variants)
    return [Timed(args, tmpdir, v, spp_map[v]) for v in variants]


def run_timings(args, tmpdir):
    timed = prepare(args, tmpdir)
    for t in timed:
        for r in range(args.repeats):
            t.run(r)
    return [t.result(args) for t in timed], timed[0].info


def serve(args, tmpdir):
    """`--serve`: load and warm up every variant, print one JSON line {"ready": true, ...};
    then each line `run` on stdin renders every variant once (in the order of --variants) and
    answers one JSON line {variant: {seconds, cpu_seconds, samples_per_second}}, so that the
    caller can alternate its own runs with these and a host whose speed drifts over minutes
    slows both sides alike. Ends at the end of stdin."""
    timed = prepare(args, tmpdir)

    def emit(obj):
        # Mitsuba draws its progress bar on stdout with carriage returns and no newline:
        # a newline first keeps the answer on a line of its own.
        print("\n" + json.dumps(obj), flush=True)

    emit({"ready": True, "threads": {t.variant: t.threads for t in timed},
          "warmup_s": {t.variant: t.warm["seconds"] for t in timed if t.warm}})
    rounds = 0
    for line in sys.stdin:
        if line.strip() != "run":
            continue
        emit({t.variant: t.run(rounds) for t in timed})
        rounds += 1


def print_table(results):
    hdr = (f"{'variant':<12} {'spp':>5} {'thr':>3} {'seconds':>8} {'samples/s':>11} "
           f"{'samp/CPU-s':>11} {'cpu util':>8} {'1st run s':>9} {'JIT s':>6}")
    print(hdr)
    print("-" * len(hdr))
    for r in results:
        util = r["median_cpu_seconds"] / r["median_seconds"]
        warm = f"{r['warmup']['seconds']:.2f}" if r["warmup"] else "-"
        jit = f"{r['warmup']['overhead_seconds']:.2f}" if r["warmup"] else "-"
        print(f"{r['variant']:<12} {r['spp']:>5} {r['threads']:>3} {r['median_seconds']:>8.3f} "
              f"{r['samples_per_second']:>11.4g} {r['samples_per_cpu_second']:>11.4g} "
              f"{util:>8.2f} {warm:>9} {jit:>6}")
    print("seconds = median of the timed renders (scene load and, for llvm, the JIT warm-up excluded);"
          "\nsamples = width*height*spp; samp/CPU-s = samples/s / threads; "
          "cpu util = process CPU time / wall time;\n1st run s = the untimed warm-up render "
          "(same spp, incl. JIT); JIT s = 1st run - median (kernels may come from ~/.drjit's cache).")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", help="glTF 2.0 file (embedded or external buffers)")
    ap.add_argument("--variants", default="scalar_rgb,llvm_ad_rgb")
    ap.add_argument("--spp", default="64",
                    help="samples per pixel: one number, or per variant: scalar_rgb=64,llvm_ad_rgb=256")
    ap.add_argument("--max-depth", type=int, default=8, help="path segments (-1 = unlimited)")
    ap.add_argument("--integrator", default="path", choices=["path", "ptracer"],
                    help="Mitsuba integrator to time: path (bidirlab's mis) or ptracer (its light tracer)")
    ap.add_argument("--rr-depth", type=int, default=None,
                    help="path integrator rr_depth (Mitsuba default 5; a value > max depth disables RR)")
    ap.add_argument("--repeats", type=int, default=3, help="timed renders per variant (median reported)")
    ap.add_argument("--threads", type=int, default=os.cpu_count(),
                    help="drjit.set_thread_count() value (default: os.cpu_count())")
    ap.add_argument("--warmup", action="store_true", help="also do a warm-up render for scalar variants")
    ap.add_argument("--check", action="store_true",
                    help="render max_depth=-1 and compare with the reference EXR (no timings unless --time)")
    ap.add_argument("--time", action="store_true", help="with --check: run the timings as well")
    ap.add_argument("--check-spp", type=int, default=1024)
    ap.add_argument("--check-variant", default="llvm_ad_rgb")
    ap.add_argument("--reference", help="reference EXR (default: scene path with .exr)")
    ap.add_argument("--block", type=int, default=16, help="block size in pixels for --check")
    ap.add_argument("--save-check", help="write the --check render to this EXR")
    ap.add_argument("--json", help="write results to this JSON file")
    ap.add_argument("--serve", action="store_true",
                    help="time one render of each variant per `run` line on stdin (see serve())")
    args = ap.parse_args()

    llvm_path = _setup_llvm_env()  # must happen before drjit is imported
    import mitsuba as mi
    import drjit as dr

    out = {
        "tool": "bench/mitsuba/mitsuba_bench.py",
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "scene": os.path.abspath(args.scene),
        "mitsuba_version": mi.__version__, "drjit_version": dr.__version__,
        "python": platform.python_version(), "host": platform.node(),
        "cpu": _cpu_name(), "cpu_count": os.cpu_count(),
        "drjit_libllvm_path": llvm_path,
        "load_average_at_start": list(os.getloadavg()),
    }
    if args.serve:
        with tempfile.TemporaryDirectory(prefix="mitsuba_bench_") as tmpdir:
            serve(args, tmpdir)
        return
    with tempfile.TemporaryDirectory(prefix="mitsuba_bench_") as tmpdir:
        if args.check:
            out["check"] = run_check(args, tmpdir)
        if not args.check or args.time:
            results, info = run_timings(args, tmpdir)
            out["scene_info"] = info
            out["results"] = results
            print(f"\n{os.path.basename(args.scene)}: {info['width']}x{info['height']}, "
                  f"{info['triangles']} triangles, path max_depth={args.max_depth}, "
                  f"Mitsuba {mi.__version__}, load avg at start {out['load_average_at_start'][0]:.2f}")
            print_table(results)
    out["load_average_at_end"] = list(os.getloadavg())
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
        print(f"wrote {args.json}")


def _cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    main()

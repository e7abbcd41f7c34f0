#!/usr/bin/env python3
"""Trace the rays bidirlab recorded through Mitsuba 3's scene: Embree, ray for ray.

Driven by `bidirlab bench --embree`, which writes into DIR (all little-endian .npy):

  triangles.npy  float32 (T, 3, 3)  the scene's triangles, in bidirlab's order
  rays.npy       float32 (N, 8)     origin xyz, direction xyz, t_max, kind (0 closest, 1 shadow)
  skip.npy       uint32  (N, 2)     the triangles bidirlab's query skips (u32::MAX: none)
  ours_t.npy     float32 (N,)       bidirlab's answer: closest hit t (inf: miss); shadow rays
                                    0 when occluded, inf when not
  ours_tri.npy   uint32  (N,)       the triangle bidirlab's closest hit found (u32::MAX: none)

The triangles become one PLY mesh (mitsuba_bench.py's writer), so Mitsuba's `prim_index` is
bidirlab's triangle index. After loading, one untimed run of every query compiles the LLVM
kernels; then each line `run` on stdin times every query once and answers one JSON line, so
that the caller can alternate its own runs with these. At the end of stdin the agreement of
the hits is printed as a last JSON line.

Timed: `scene.ray_intersect_preliminary` (the traversal alone: t, primitive, shape; the
full `ray_intersect` would add the surface interaction) and `scene.ray_test` on one
wavefront of all the rays in `llvm_ad_rgb` (Embree's packet queries). Rays/s per wall second
and per CPU second (the machine may be shared). Embree's single-ray queries are timed by
bidirlab itself, in its own process (src/cli/embree_single_ray.rs); when it wrote their
answers (embree1_t.npy, embree1_tri.npy), the agreement line compares them with the packets'.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mitsuba_bench import _set_variant, _setup_llvm_env, _write_ply  # noqa: E402

NONE = np.uint32(0xFFFFFFFF)


def load(d):
    f = {k: np.load(os.path.join(d, k + ".npy"))
         for k in ("triangles", "rays", "skip", "ours_t", "ours_tri")}
    f["shadow"] = f["rays"][:, 7] == 1
    return f


def clock(fn):
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


class Llvm:
    """One wavefront per query kind, in llvm_ad_rgb."""

    def __init__(self, ply, f, threads):
        self.mi, self.dr, self.threads = _set_variant("llvm_ad_rgb", threads)
        mi, dr = self.mi, self.dr
        mi.set_log_level(mi.LogLevel.Warn)
        self.scene = mi.load_dict({"type": "scene", "mesh": {"type": "ply", "filename": ply,
                                                             "face_normals": True}})
        self.rays = {}
        for name, sel in (("closest", ~f["shadow"]), ("shadow", f["shadow"])):
            r = f["rays"][sel]
            ray = mi.Ray3f(mi.Point3f(*(r[:, i].copy() for i in range(3))),
                           mi.Vector3f(*(r[:, i].copy() for i in range(3, 6))))
            ray.maxt = mi.Float(r[:, 6].copy())
            dr.eval(ray)
            self.rays[name] = (ray, len(r))

    def closest(self):
        pi = self.scene.ray_intersect_preliminary(self.rays["closest"][0], coherent=False)
        self.dr.eval(pi.t, pi.prim_index)
        self.dr.sync_thread()
        return pi

    def shadow(self):
        hit = self.scene.ray_test(self.rays["shadow"][0], coherent=False)
        self.dr.eval(hit)
        self.dr.sync_thread()
        return hit

    def shadow_blocker(self):
        """What blocks each shadow ray: the closest hit before its t_max."""
        return self.scene.ray_intersect_preliminary(self.rays["shadow"][0], coherent=False)

    def run(self):
        out = {}
        for name in ("closest", "shadow"):
            wall, cpu = clock(getattr(self, name))
            n = self.rays[name][1]
            out[name] = {"rays": n, "per_s": n / wall, "per_cpu_s": n / max(cpu, 1e-9)}
        return out


def single_ray_answers(d):
    """Embree's single-ray answers, which bidirlab wrote beside the rays (embree1_t.npy,
    embree1_tri.npy, in the order of rays.npy), or None."""
    paths = [os.path.join(d, f"embree1_{k}.npy") for k in ("t", "tri")]
    if not all(os.path.exists(p) for p in paths):
        return None
    return {"t": np.load(paths[0]), "tri": np.load(paths[1])}


def barycentric_margin(tris, idx, o, d, t):
    """The smallest barycentric coordinate of o + t·d on triangle idx (float64): near 0 at an
    edge or a vertex."""
    p = o.astype(np.float64) + t[:, None].astype(np.float64) * d.astype(np.float64)
    a, b, c = (tris[idx, k].astype(np.float64) for k in range(3))
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    w1 = np.einsum("ij,ij->i", np.cross(p - a, c - a), n) / nn
    w2 = np.einsum("ij,ij->i", np.cross(b - a, p - a), n) / nn
    return np.minimum(np.minimum(w1, w2), 1 - w1 - w2)


EDGE = 1e-4  # barycentric margin below which a hit counts as at an edge or vertex
REL_T = 1e-4


def agreement(llvm, f, single=None):
    """How often Embree (llvm wavefront) and bidirlab agree, with the disagreements sorted."""
    rays, skip, tris = f["rays"], f["skip"], f["triangles"]
    res = {}
    # closest hits
    sel = ~f["shadow"]
    pi = llvm.closest()
    t_m = np.array(pi.t)
    hit_m = np.array(pi.is_valid())
    prim_m = np.where(hit_m, np.array(pi.prim_index).astype(np.uint32), NONE)
    t_o, prim_o, sk = f["ours_t"][sel], f["ours_tri"][sel], skip[sel]
    r = rays[sel]
    hit_o = np.isfinite(t_o)
    same_hit = hit_o == hit_m
    both = hit_o & hit_m
    close_t = np.zeros_like(both)
    close_t[both] = np.abs(t_o[both] - t_m[both]) <= REL_T * np.maximum(t_o[both], t_m[both])
    # Embree has no list of triangles to skip: a ray leaving a triangle may meet it again at
    # t ≈ 0 (the origin is pushed off by a few ulps only, where Mitsuba's own rays are pushed
    # off by about 1e-4 of the coordinates' magnitude)
    self_hit = hit_m & ((prim_m == sk[:, 0]) | (prim_m == sk[:, 1]))
    wrong = ~(same_hit & (~both | close_t))
    margin = np.full(len(r), np.inf)
    for who, h, prim, t in (("ours", hit_o, prim_o, t_o), ("theirs", hit_m, prim_m, t_m)):
        m = wrong & h
        if m.any():
            margin[m] = np.minimum(margin[m], barycentric_margin(
                tris, prim[m].astype(np.int64), r[m, :3], r[m, 3:6], t[m]))
    at_edge = wrong & ~self_hit & (margin < EDGE)
    # both hit, with t apart by more than 1e-4 of t but the hit points by less than what f32
    # coordinates resolve (short rays leaving a corner: t of 1e-3 and less)
    gap = np.full(len(r), np.inf)
    gap[both] = np.abs(t_o[both] - t_m[both]) * np.linalg.norm(r[both, 3:6], axis=1)
    scale = np.abs(r[:, :3]).max(axis=1) + 1
    precision = wrong & both & ~self_hit & ~at_edge & (gap <= 1e-6 * scale)
    other = wrong & ~self_hit & ~at_edge & ~precision
    res["closest"] = {
        "rays": int(sel.sum()), "hit_miss_agree": float(same_hit.mean()),
        "both_hit": int(both.sum()), "t_agree_of_both_hit": float(close_t[both].mean()) if both.any() else 1.0,
        "same_triangle_of_both_hit": float((prim_o[both] == prim_m[both]).mean()) if both.any() else 1.0,
        "disagree": int(wrong.sum()), "disagree_self_hit": int((wrong & self_hit).sum()),
        "disagree_at_edge": int(at_edge.sum()), "disagree_precision": int(precision.sum()),
        "disagree_other": int(other.sum()),
        "examples": [
            {"class": "edge" if at_edge[i] else "precision" if precision[i] else "other",
             "ray": r[i].tolist(), "skip": sk[i].tolist(), "ours": [float(t_o[i]), int(prim_o[i])],
             "theirs": [float(t_m[i]), int(prim_m[i])], "margin": float(margin[i])}
            # the unexplained first
            for i in np.concatenate([np.flatnonzero(other), np.flatnonzero(wrong & ~self_hit & ~other)])[:3]],
    }
    # shadow rays: occluded or not; where they differ, what Embree's closest hit before t_max is
    sel = f["shadow"]
    occ_m = np.array(llvm.shadow())
    occ_o = f["ours_t"][sel] == 0
    sk, r = skip[sel], rays[sel]
    wrong = occ_m != occ_o
    pi = llvm.shadow_blocker()
    llvm.dr.eval(pi.t, pi.prim_index)
    prim_b = np.where(np.array(pi.is_valid()), np.array(pi.prim_index).astype(np.uint32), NONE)
    t_b = np.array(pi.t)
    self_hit = (prim_b == sk[:, 0]) | (prim_b == sk[:, 1])
    margin = np.full(len(r), np.inf)
    m = wrong & (prim_b != NONE)
    if m.any():
        margin[m] = barycentric_margin(tris, prim_b[m].astype(np.int64), r[m, :3], r[m, 3:6], t_b[m])
    at_edge = wrong & ~self_hit & (margin < EDGE)
    other = wrong & ~self_hit & ~at_edge
    res["shadow"] = {
        "rays": int(sel.sum()), "agree": float((~wrong).mean()), "occluded_ours": float(occ_o.mean()),
        "disagree": int(wrong.sum()), "disagree_self_hit": int((wrong & self_hit).sum()),
        "disagree_only_embree_occluded": int((wrong & occ_m).sum()),
        "disagree_at_edge": int(at_edge.sum()), "disagree_other": int(other.sum()),
        "examples": [
            {"class": "edge" if at_edge[i] else "other",
             "ray": r[i].tolist(), "skip": sk[i].tolist(), "ours_occluded": bool(occ_o[i]),
             "embree_blocker": [float(t_b[i]), int(prim_b[i])], "margin": float(margin[i])}
            for i in np.concatenate([np.flatnonzero(other), np.flatnonzero(wrong & ~self_hit & ~other)])[:3]],
    }
    if single is not None:  # Embree's single-ray queries against its packets, same rays
        hit_1 = np.isfinite(single["t"][~f["shadow"]])
        tri_1 = single["tri"][~f["shadow"]]
        both_1 = hit_1 & hit_m
        res["single_ray_matches_llvm"] = {
            "closest_hit_miss": float((hit_1 == hit_m).mean()),
            "closest_triangle_of_both_hit": float((tri_1[both_1] == prim_m[both_1]).mean())
            if both_1.any() else 1.0,
            "shadow": float(((single["t"][f["shadow"]] == 0) == occ_m).mean()),
        }
    return res


def emit(obj):
    """One JSON line; infinities (rays without a t_max, misses) as the strings "inf" and
    "-inf", which strict JSON readers such as serde_json accept."""
    def clean(x):
        if isinstance(x, float) and not np.isfinite(x):
            return str(x)
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    print(json.dumps(clean(obj), allow_nan=False), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="folder with the .npy files bidirlab wrote")
    ap.add_argument("--threads", type=int, default=1, help="drjit.set_thread_count (1: the calling thread only)")
    args = ap.parse_args()
    _setup_llvm_env()  # before drjit is imported
    f = load(args.dir)
    ply = os.path.join(args.dir, "triangles.ply")
    tris = f["triangles"]
    _write_ply(ply, tris.reshape(-1, 3), np.arange(3 * len(tris), dtype=np.uint32).reshape(-1, 3))
    variants = {}
    llvm = variants["llvm_ad_rgb"] = Llvm(ply, f, args.threads)
    # untimed: traces and compiles the kernels (later runs find them in Dr.Jit's cache)
    warm = {name: clock(getattr(llvm, name))[0] for name in ("closest", "shadow")}
    emit({"ready": True, "threads": llvm.dr.thread_count(), "warmup_s": warm})
    for line in sys.stdin:
        if line.strip() != "run":
            continue
        out = {}
        for name, v in variants.items():
            out[name] = v.run()
        emit(out)
    res = agreement(llvm, f, single_ray_answers(args.dir))
    emit({"agreement": res})


if __name__ == "__main__":
    main()

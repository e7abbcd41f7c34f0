#!/usr/bin/env python3
"""Instructions per sample and per ray query, bidirlab's `mis` against Mitsuba 3's `path`
(scalar_rgb, whose queries are Embree's single-ray calls), counted by valgrind's callgrind.

Instruction counts are exact and do not move with the machine's load, so this comparison
holds where timings on a shared machine do not. Both renderers render the same glTF scene at
the same resolution, samples per pixel and depth on one thread; from each callgrind profile:

  * the render's instructions (Mitsuba: SamplingIntegrator::render; bidirlab: render_pass),
    everything beneath counted, divided by the samples;
  * the ray queries' instructions and their number (Mitsuba: rtcIntersect1 and rtcOccluded1;
    bidirlab: Accel::query_avx2, closest-hit and shadow queries both);
  * the rest: shading, sampling, light selection, film work.

Example (a few minutes; needs valgrind, mitsuba and a release build of bidirlab):
  python3 bench/mitsuba/instructions.py --scenes cornell-box,lamp-caustic
"""

import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# The Mitsuba side, run under valgrind: one scalar_rgb render on one thread.
MITSUBA_RENDER = r"""
import sys, tempfile
sys.path.insert(0, %r)
import mitsuba as mi, drjit as dr
mi.set_variant("scalar_rgb")
dr.set_thread_count(1)
import mitsuba_bench as mb
size, spp, depth = %d, %d, %d
d, _ = mb.gltf_to_mitsuba_dict(%r, tempfile.mkdtemp(), max_depth=depth, spp=spp,
                               resolution=(size, size))
mi.render(mi.load_dict(d), spp=spp)
"""


def callgrind(cmd, out):
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"] + cmd,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def inclusive(profile, patterns):
    """The first inclusive count of a function whose name matches each pattern."""
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", profile],
                          check=True, capture_output=True, text=True).stdout
    found = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+) \([^)]*\)\s+(.*)", line)
        if m:
            for p in patterns:
                if p not in found and re.search(p, m.group(2)):
                    found[p] = int(m.group(1).replace(",", ""))
    return found


def calls(profile, patterns):
    """How often the functions whose names match each pattern were called."""
    names, counts, callee = {}, collections.Counter(), None
    with open(profile) as f:
        for line in f:
            m = re.match(r"(c?fn)=\((\d+)\)(?: (.*))?", line)
            if m:
                kind, ident, name = m.groups()
                if name:
                    names[ident] = name.strip()
                if kind == "cfn":
                    callee = ident
                continue
            m = re.match(r"calls=(\d+)", line)
            if m and callee:
                counts[callee] += int(m.group(1))
    return {p: sum(c for i, c in counts.items() if re.search(p, names.get(i, ""))) for p in patterns}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="cornell-box,caustic-glass,veach-mis,door,lamp-caustic")
    ap.add_argument("--size", type=int, default=32, help="image width and height")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--bidirlab", default=os.path.join(ROOT, "target", "release", "bidirlab"))
    ap.add_argument("--python", default=sys.executable,
                    help="the Python that runs Mitsuba (the interpreter itself, not a shim that "
                         "execs it, or callgrind follows the shim)")
    args = ap.parse_args()
    samples = args.size * args.size * args.spp
    tmp = tempfile.mkdtemp(prefix="bidirlab-instructions-")
    print(f"instructions (callgrind) per sample and per ray query, {args.size}x{args.size}, "
          f"{args.spp} spp, max depth {args.max_depth}, one thread")
    print(f"{'scene':<14} {'Mitsuba/spp':>11} {'Embree/spp':>10} {'Embree/ray':>10} "
          f"{'(closest, shadow)':>17} {'rays/spp':>8} {'rest':>6} | {'ours/spp':>8} "
          f"{'BVH/spp':>7} {'BVH/ray':>7} {'rays/spp':>8} {'rest':>6}")
    for scene in args.scenes.split(","):
        gltf = os.path.join(ROOT, "assets", scene + ".gltf")
        if not os.path.exists(gltf):
            sys.exit(f"{gltf}: no such scene")
        script = os.path.join(tmp, "render.py")
        with open(script, "w") as f:
            f.write(MITSUBA_RENDER % (HERE, args.size, args.spp, args.max_depth, gltf))
        theirs = os.path.join(tmp, f"{scene}.mitsuba.out")
        callgrind([args.python, script], theirs)
        render, hit, test = r"SamplingIntegrator.*::render\(", r"mitsuba::rtcIntersect1", r"mitsuba::rtcOccluded1"
        n = inclusive(theirs, [render, hit, test])
        c = calls(theirs, [hit, test])
        ours = os.path.join(tmp, f"{scene}.bidirlab.out")
        callgrind([args.bidirlab, "render", scene, "-i", "mis", "--width", str(args.size), "--height",
                   str(args.size), "--spp", str(args.spp), "--max-depth", str(args.max_depth),
                   "--threads", "1", "-o", os.path.join(tmp, scene + ".exr")], ours)
        pass_fn, query = r"src/render\.rs:bidirlab::render::render_pass", r"bidirlab::accel::Accel::query_avx2"
        m = inclusive(ours, [pass_fn, query])
        q = calls(ours, [query])[query]
        rays = c[hit] + c[test]
        embree = n[hit] + n[test]
        print(f"{scene:<14} {n[render] / samples:>11.0f} {embree / samples:>10.0f} {embree / rays:>10.0f} "
              f"{'(' + format(n[hit] / c[hit], '.0f') + ', ' + format(n[test] / c[test], '.0f') + ')':>17} "
              f"{rays / samples:>8.2f} {(n[render] - embree) / samples:>6.0f} | "
              f"{m[pass_fn] / samples:>8.0f} {m[query] / samples:>7.0f} {m[query] / q:>7.0f} "
              f"{q / samples:>8.2f} {(m[pass_fn] - m[query]) / samples:>6.0f}", flush=True)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Write bidirlab's teaching scenes as glTF 2.0 files (issue 10).

    python3 bench/scenes/make_scenes.py            # all four, into assets/
    python3 bench/scenes/make_scenes.py door -o /tmp/scenes

Scenes (each states its purpose in its top-level `extras.purpose`):

  veach-mis      Veach's MIS scene (thesis fig. 9.2): four GGX plates of decreasing
                 roughness reflecting four spherical lights of equal power.
  door           a closed room lit only through a door left ajar from a lit room next to it
                 (the idea of Veach's fig. 10.11).
  lamp-caustic   a point light over a diffuse table with a glass sphere and a mirror ring:
                 caustics only light paths render, some seen through the glass.
  glossy-corner  GGX and Lambertian surfaces meeting at corners right next to an area light.

Everything follows /work/shared/SCENES.md: meters, +Y up, one embedded base64 buffer,
flat shading (each triangle has its own three vertices, NORMAL = the face normal of the
counter-clockwise winding), one perspective camera, resolution in `extras.resolution`,
materials only from SCENES.md's mapping, emitters one-sided along the CCW normal with a
black base colour, punctual lights only as KHR_lights_punctual point lights.

The output is deterministic: plain numpy float64 geometry rounded once to float32,
fixed JSON key order, no timestamps. Needs Python 3 and numpy only.
"""

import argparse
import base64
import json
import math
import os
import sys

import numpy as np

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

# --------------------------------------------------------------------------------------
# geometry helpers (float64, triangles as (n, 3, 3) arrays, CCW = front)
# --------------------------------------------------------------------------------------


def v3(*a):
    return np.array(a, dtype=np.float64)


def normalize(v):
    return v / np.linalg.norm(v)


def quad(c, u, v):
    """Rectangle centre c, half-edges u and v; front face (CCW normal) along cross(u, v)."""
    c, u, v = map(np.asarray, (c, u, v))
    p = [c - u - v, c + u - v, c + u + v, c - u + v]
    return np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]], dtype=np.float64)


def rect(p0, p1, p2, p3):
    """Quad from four corners in CCW order (seen from its front)."""
    return np.array([[p0, p1, p2], [p0, p2, p3]], dtype=np.float64)


def box(lo, hi):
    """Axis-aligned box, faces outward."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    ex, ey, ez = v3(h[0], 0, 0), v3(0, h[1], 0), v3(0, 0, h[2])
    return np.concatenate([
        quad(c + ex, ey, ez), quad(c - ex, ez, ey),
        quad(c + ey, ez, ex), quad(c - ey, ex, ez),
        quad(c + ez, ex, ey), quad(c - ez, ey, ex),
    ])


def rot_y(deg):
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def transform(tris, m=np.eye(3), t=(0, 0, 0), pivot=(0, 0, 0)):
    pivot = np.asarray(pivot, float)
    return (tris - pivot) @ np.asarray(m).T + pivot + np.asarray(t, float)


def icosphere(center, radius, subdiv):
    """Geodesic sphere, 20·4^subdiv triangles, CCW outward."""
    t = (1 + 5 ** 0.5) / 2
    verts = [normalize(v3(*p)) for p in [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
        (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    tris = np.array([[verts[a], verts[b], verts[c]] for a, b, c in faces])
    for _ in range(subdiv):
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab = (a + b) / np.linalg.norm(a + b, axis=1, keepdims=True)
        bc = (b + c) / np.linalg.norm(b + c, axis=1, keepdims=True)
        ca = (c + a) / np.linalg.norm(c + a, axis=1, keepdims=True)
        tris = np.concatenate([np.stack(x, axis=1) for x in
                               ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert (np.einsum("ij,ij->i", n, tris.mean(axis=1)) > 0).all(), "icosphere winding"
    return tris * radius + np.asarray(center, float)


def cylinder_shell(center, radius, y0, y1, segments):
    """Open cylinder (no caps) about +Y through center's x, z; CCW outward."""
    cx, cz = center[0], center[2]
    out = []
    for i in range(segments):
        a0, a1 = 2 * math.pi * i / segments, 2 * math.pi * (i + 1) / segments
        p0 = v3(cx + radius * math.cos(a0), y0, cz + radius * math.sin(a0))
        p1 = v3(cx + radius * math.cos(a1), y0, cz + radius * math.sin(a1))
        q0, q1 = p0 + v3(0, y1 - y0, 0), p1 + v3(0, y1 - y0, 0)
        out.append(rect(p0, q0, q1, p1))  # outward
    return np.concatenate(out)


def annulus(center, r_in, r_out, y, segments, up=True):
    """Flat ring in the plane y, CCW facing +Y (up) or -Y."""
    cx, cz = center[0], center[2]
    out = []
    for i in range(segments):
        a0, a1 = 2 * math.pi * i / segments, 2 * math.pi * (i + 1) / segments
        pi0 = v3(cx + r_in * math.cos(a0), y, cz + r_in * math.sin(a0))
        pi1 = v3(cx + r_in * math.cos(a1), y, cz + r_in * math.sin(a1))
        po0 = v3(cx + r_out * math.cos(a0), y, cz + r_out * math.sin(a0))
        po1 = v3(cx + r_out * math.cos(a1), y, cz + r_out * math.sin(a1))
        out.append(rect(pi0, pi1, po1, po0))
    tris = np.concatenate(out)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    if (n[:, 1] > 0).all() != up:
        tris = tris[:, [0, 2, 1]]
    return tris


def look_at_quat(eye, target, up=(0, 1, 0)):
    """Rotation (x, y, z, w) of a glTF camera at eye looking at target (camera looks -Z)."""
    f = normalize(np.asarray(target, float) - np.asarray(eye, float))
    z = -f
    x = normalize(np.cross(np.asarray(up, float), z))
    y = np.cross(z, x)
    m = np.stack([x, y, z], axis=1)  # columns are the camera's axes in world space
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1) * 2
        w, qx, qy, qz = s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, qx, qy, qz = (m[2, 1] - m[1, 2]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, qx, qy, qz = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, qx, qy, qz = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4
    q = np.array([qx, qy, qz, w])
    return [round(float(c), 12) for c in q / np.linalg.norm(q)]


# --------------------------------------------------------------------------------------
# materials (SCENES.md's mapping only)
# --------------------------------------------------------------------------------------


def lambert(name, rgb):
    return {"name": name, "pbrMetallicRoughness": {
        "baseColorFactor": [*map(float, rgb), 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}}


def mirror(name, rgb):
    return {"name": name, "pbrMetallicRoughness": {
        "baseColorFactor": [*map(float, rgb), 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}}


def ggx(name, rgb, alpha):
    """Rough conductor; glTF roughness = sqrt(alpha) (SCENES.md: alpha = roughness²)."""
    r = math.sqrt(alpha)
    assert 0 < r < 1
    return {"name": name, "extras": {"ggx_alpha": alpha}, "pbrMetallicRoughness": {
        "baseColorFactor": [*map(float, rgb), 1.0], "metallicFactor": 1.0, "roughnessFactor": r}}


def glass(name, ior=1.5):
    return {"name": name, "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                       "KHR_materials_ior": {"ior": float(ior)}}}


def emitter(name, rgb, strength):
    """One-sided along the CCW normal; radiance = rgb × strength W/(sr·m²); black base."""
    return {"name": name, "doubleSided": False, "pbrMetallicRoughness": {
        "baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "emissiveFactor": [*map(float, rgb)],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": float(strength)}}}


# --------------------------------------------------------------------------------------
# glTF writer
# --------------------------------------------------------------------------------------


class Gltf:
    def __init__(self, name, purpose, resolution=(256, 256)):
        self.name, self.purpose, self.resolution = name, purpose, list(resolution)
        self.materials, self.mat_index = [], {}
        self.meshes, self.nodes = [], []
        self.lights = []
        self.camera = None
        self.extras = {}
        self.blob = bytearray()
        self.views, self.accessors = [], []

    def material(self, m):
        if m["name"] not in self.mat_index:
            self.mat_index[m["name"]] = len(self.materials)
            self.materials.append(m)
        return self.mat_index[m["name"]]

    def _view(self, data, target):
        while len(self.blob) % 4:
            self.blob += b"\0"
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data),
                           "target": target})
        self.blob += data
        return len(self.views) - 1

    def mesh(self, name, tris, mat):
        """Add a node with one flat-shaded triangle primitive (3 own vertices per triangle)."""
        tris = np.asarray(tris, dtype=np.float64)
        assert tris.ndim == 3 and tris.shape[1:] == (3, 3)
        pos = tris.astype(np.float32).reshape(-1, 3)
        p = pos.astype(np.float64).reshape(-1, 3, 3)
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        assert (ln > 0).all(), f"{name}: degenerate triangle"
        nrm = np.repeat((n / ln).astype(np.float32), 3, axis=0)
        idx = np.arange(len(pos), dtype=np.uint32)
        a_pos = len(self.accessors)
        self.accessors.append({"bufferView": self._view(pos.astype("<f4").tobytes(), 34962),
                               "componentType": 5126, "count": len(pos), "type": "VEC3",
                               "min": [float(x) for x in pos.min(axis=0)],
                               "max": [float(x) for x in pos.max(axis=0)]})
        self.accessors.append({"bufferView": self._view(nrm.astype("<f4").tobytes(), 34962),
                               "componentType": 5126, "count": len(nrm), "type": "VEC3"})
        self.accessors.append({"bufferView": self._view(idx.astype("<u4").tobytes(), 34963),
                               "componentType": 5125, "count": len(idx), "type": "SCALAR"})
        self.meshes.append({"name": name, "primitives": [{
            "attributes": {"POSITION": a_pos, "NORMAL": a_pos + 1}, "indices": a_pos + 2,
            "material": self.material(mat), "mode": 4}]})
        self.nodes.append({"name": name, "mesh": len(self.meshes) - 1})
        return len(tris)

    def point_light(self, name, position, rgb, intensity):
        """KHR_lights_punctual point light: intensity × colour is W/sr (SCENES.md)."""
        self.lights.append({"name": name, "type": "point", "color": [*map(float, rgb)],
                            "intensity": float(intensity)})
        self.nodes.append({"name": name, "translation": [float(c) for c in position],
                           "extensions": {"KHR_lights_punctual": {"light": len(self.lights) - 1}}})

    def set_camera(self, eye, target, yfov_deg, znear=0.01, up=(0, 1, 0)):
        self.camera = {"name": "camera", "type": "perspective", "perspective": {
            "yfov": math.radians(yfov_deg), "aspectRatio": self.resolution[0] / self.resolution[1],
            "znear": znear}}
        self.nodes.append({"name": "camera", "camera": 0,
                           "translation": [float(c) for c in eye],
                           "rotation": look_at_quat(eye, target, up)})
        self.extras["camera_target"] = [float(c) for c in target]

    def triangles(self):
        return sum(self.accessors[m["primitives"][0]["indices"]]["count"] // 3 for m in self.meshes)

    def to_json(self):
        assert self.camera is not None
        used = set()
        for m in self.materials:
            used.update(m.get("extensions", {}).keys())
        if self.lights:
            used.add("KHR_lights_punctual")
        doc = {
            "asset": {"version": "2.0", "generator": "bidirlab bench/scenes/make_scenes.py"},
            "extensionsUsed": sorted(used),
            "extras": {"resolution": self.resolution, "purpose": self.purpose, "units": "meters",
                       **self.extras},
            "scene": 0,
            "scenes": [{"name": self.name, "nodes": list(range(len(self.nodes)))}],
            "nodes": self.nodes,
            "cameras": [self.camera],
            "meshes": self.meshes,
            "materials": self.materials,
            "accessors": self.accessors,
            "bufferViews": self.views,
            "buffers": [{"byteLength": len(self.blob),
                         "uri": "data:application/octet-stream;base64,"
                                + base64.b64encode(bytes(self.blob)).decode("ascii")}],
        }
        if self.lights:
            doc["extensions"] = {"KHR_lights_punctual": {"lights": self.lights}}
        return json.dumps(doc, indent=1) + "\n"


# --------------------------------------------------------------------------------------
# the scenes
# --------------------------------------------------------------------------------------

WARM = (1.0, 0.7607168107902321, 0.36730135421765375)  # cornell-box's light colour


def veach_mis():
    g = Gltf("veach-mis",
             "Veach's multiple importance sampling scene: four GGX plates of decreasing roughness "
             "reflect four spherical lights of equal power whose radii span a factor of 64, so BSDF "
             "sampling wins where a sharp plate reflects a large light, light sampling where a rough "
             "plate reflects a small one, and MIS wins everywhere.")
    # layout after Veach's (and Mitsuba's veach-mis) scene, scaled to meters: the camera
    # 6 m away looks down on four plates stepping down towards it, the lights sit in a
    # row above the farthest plate
    eye, target = v3(0, 0.8, 6.0), v3(0, -0.5, 1.0)
    light_y, light_z = 0.0, 0.0
    xs = [-1.35, -0.45, 0.45, 1.35]
    radii = [0.00625, 0.025, 0.1, 0.4]  # a factor 4 apart, 64 in all
    power = 3.0  # W per light (white): radiance = power / (4 π² r²)
    info = []
    for i, (x, r) in enumerate(zip(xs, radii)):
        L = power / (4 * math.pi ** 2 * r * r)
        g.mesh(f"light_{i}", icosphere((x, light_y, light_z), r, 3),
               emitter(f"light_r{r}", (1.0, 1.0, 1.0), L))
        info.append({"radius": r, "radiance": L, "power_W": power})
    # plates, farthest (top of the image) sharpest; each tilted so that the camera sees the
    # light row's centre mirrored at the plate's centre, so every plate shows all four
    lc = v3(0, light_y, light_z)
    alphas = [0.005, 0.02, 0.05, 0.1]  # GGX alpha, far to near (Mitsuba's veach-mis values)
    ys = [-0.92, -1.18, -1.41, -1.62]
    zs = [-0.22, 0.36, 0.94, 1.52]
    half_w, half_d = 2.0, 0.29
    plates = []
    for k, (a, y, z) in enumerate(zip(alphas, ys, zs)):
        p = v3(0, y, z)
        n = normalize(normalize(eye - p) + normalize(lc - p))
        ex = v3(half_w, 0, 0)
        ed = normalize(np.cross(n, ex)) * half_d  # in-plane, perpendicular to x
        tris = quad(p, ex, ed)
        if np.dot(np.cross(tris[0, 1] - tris[0, 0], tris[0, 2] - tris[0, 0]), n) < 0:
            tris = tris[:, [0, 2, 1]]
        g.mesh(f"plate_{k}", tris, ggx(f"plate_alpha_{a}", (0.85, 0.85, 0.85), a))
        plates.append({"alpha": a, "centre": p.tolist(), "normal": n.tolist()})
    # a dark back wall behind the lights, lit directly. It stops just below the top plate's
    # upper edge (as the camera sees it), and there is no floor: what the camera sees below
    # and between the plates is black, not surfaces lit only through the plates (glossy
    # caustics, which no integrator here converges on quickly)
    dark = lambert("backdrop", (0.15, 0.15, 0.15))
    g.mesh("back_wall", quad(v3(0, 0.65, -1.5), v3(4.0, 0, 0), v3(0, 1.65, 0)), dark)
    g.set_camera(eye, target, 36.0)
    g.extras["lights"] = info
    g.extras["plates"] = plates
    return g


def door():
    g = Gltf("door",
             "A closed room lit only through a door left ajar from a lit room next to it: all light "
             "arrives after diffuse bounces through a 9 cm gap, which camera paths find rarely and "
             "light paths easily, so light tracing and virtual point lights win; BDPT, joining every "
             "pair of vertices of its long sub-paths, pays for all of them and gains little over the "
             "path tracer, and VCM's merges add only their cost on diffuse walls.")
    W, H = 2.0, 2.5             # room A (camera): x in [-W, W], z in [0, zA], y in [0, H]
    zA = 4.0
    bx0, bx1, zB = -1.0, 1.5, -1.8  # room B (light): x in [bx0, bx1], z in [zB, 0]
    x0, x1, dh = 0.2, 1.1, 2.1      # door opening in the dividing wall z = 0
    wall = lambert("wall", (0.8, 0.8, 0.78))
    floor = lambert("floor", (0.6, 0.5, 0.4))
    doorm = lambert("door", (0.7, 0.7, 0.7))
    # one floor and one ceiling under both rooms (the parts outside room B are never reached)
    g.mesh("floor", quad(v3(0, 0, (zA + zB) / 2), v3(0, 0, (zA - zB) / 2), v3(W, 0, 0)), floor)
    g.mesh("ceiling", quad(v3(0, H, (zA + zB) / 2), v3(W, 0, 0), v3(0, 0, (zA - zB) / 2)), wall)
    walls = [
        quad(v3(-W, H / 2, zA / 2), v3(0, H / 2, 0), v3(0, 0, zA / 2)),         # A left
        quad(v3(W, H / 2, zA / 2), v3(0, 0, zA / 2), v3(0, H / 2, 0)),          # A right
        quad(v3(0, H / 2, zA), v3(0, H / 2, 0), v3(W, 0, 0)),                   # A end
        quad(v3(bx0, H / 2, zB / 2), v3(0, H / 2, 0), v3(0, 0, -zB / 2)),       # B left
        quad(v3(bx1, H / 2, zB / 2), v3(0, 0, -zB / 2), v3(0, H / 2, 0)),       # B right
        quad(v3((bx0 + bx1) / 2, H / 2, zB), v3((bx1 - bx0) / 2, 0, 0), v3(0, H / 2, 0)),  # B end
    ]
    g.mesh("walls", np.concatenate(walls), wall)
    # the dividing wall z = 0 (zero thickness, both sides Lambertian) with the opening
    parts = [rect(v3(-W, 0, 0), v3(x0, 0, 0), v3(x0, H, 0), v3(-W, H, 0)),
             rect(v3(x1, 0, 0), v3(W, 0, 0), v3(W, H, 0), v3(x1, H, 0)),
             rect(v3(x0, dh, 0), v3(x1, dh, 0), v3(x1, H, 0), v3(x0, H, 0))]
    g.mesh("dividing_wall", np.concatenate(parts), wall)
    # the door: 4 cm slab hinged at (x0, 0) on room A's face, swung 6° into room B; its
    # free edge leaves a gap of 2·0.9·sin(3°) = 9.4 cm to the jamb, open towards room B's
    # right wall (x = bx1), 40 cm away
    angle = 6.0
    slab = box(v3(x0, 0, -0.04), v3(x1, dh, 0))
    g.mesh("door", transform(slab, rot_y(angle), pivot=v3(x0, 0, 0)), doorm)
    # the light: on room B's left wall, facing +x, onto room B's right wall next to the
    # gap. Light crosses the gap only travelling -x, so no straight line joins the light
    # to room A: every path to room A bounces in room B first
    lw, lh = 0.35, 0.25
    g.mesh("light", quad(v3(bx0 + 0.002, 1.3, zB / 2), v3(0, lh, 0), v3(0, 0, lw)),
           emitter("light", (1.0, 0.9, 0.8), 600.0))
    g.set_camera(v3(1.6, 1.55, 3.7), v3(-0.4, 0.85, 0.0), 62.0)
    g.extras["door"] = {"opening_x": [x0, x1], "opening_height": dh, "angle_deg": angle}
    return g


def lamp_caustic():
    g = Gltf("lamp-caustic",
             "A point light (a delta light: no camera path can hit it) over a diffuse table with a "
             "glass sphere and a mirror ring: their caustics on the table only light-started paths "
             "render, and the caustics seen through the glass (specular-diffuse-specular) only "
             "merging renders.")
    ty = 0.75
    table = lambert("table", (0.72, 0.66, 0.58))
    g.mesh("table_top", box(v3(-0.6, ty - 0.035, -0.4), v3(0.6, ty, 0.4)), table)
    legs = [box(v3(sx * 0.55 - 0.025, 0, sz * 0.35 - 0.025), v3(sx * 0.55 + 0.025, ty - 0.035, sz * 0.35 + 0.025))
            for sx in (-1, 1) for sz in (-1, 1)]
    g.mesh("table_legs", np.concatenate(legs), table)
    g.mesh("floor", quad(v3(0, 0, 0), v3(0, 0, 2.0), v3(2.0, 0, 0)), lambert("floor", (0.35, 0.35, 0.38)))
    g.mesh("back_wall", quad(v3(0, 1.2, -1.0), v3(2.0, 0, 0), v3(0, 1.2, 0)), lambert("wall", (0.6, 0.6, 0.6)))
    # glass sphere resting on the table (1 mm above it), dense: 81 920 triangles
    R = 0.1
    sc = v3(0.1, ty + R + 0.001, 0.1)
    g.mesh("glass_sphere", icosphere(sc, R, 6), glass("glass"))
    # mirror ring: a 4 mm metal band (outer and inner wall, flat top), its foot sunk 1 cm
    # into the table top so that no light passes under it
    rc, r_out, r_in, rh, seg = v3(-0.2, ty, -0.15), 0.11, 0.106, 0.055, 192
    outer = cylinder_shell(rc, r_out, ty - 0.01, ty + rh, seg)
    inner = cylinder_shell(rc, r_in, ty - 0.01, ty + rh, seg)[:, [0, 2, 1]]  # facing the axis
    top = annulus(rc, r_in, r_out, ty + rh, seg, up=True)
    g.mesh("mirror_ring", np.concatenate([outer, inner, top]), mirror("gold_mirror", (0.95, 0.75, 0.4)))
    g.point_light("lamp", v3(0.45, 1.2, 0.3), (1.0, 1.0, 1.0), 1.0)
    g.set_camera(v3(-0.08, 1.32, 0.85), v3(-0.04, ty, -0.04), 36.0)
    return g


def glossy_corner():
    g = Gltf("glossy-corner",
             "GGX and Lambertian surfaces meeting at corners right next to an area light: where "
             "virtual point lights splotch and clamping them darkens the corners, and where photon "
             "mapping blurs contact shadows and glossy reflections.")
    # a closed room x, y in [-1, 1], z in [-1, 4]: the camera (cornell-box's, raised 30 cm
    # and looking a little down) stands at z = 3.9 with the front wall behind it, so glossy
    # surfaces reflect a lit room, not a void
    zf = 4.0
    zc, hz = (zf - 1.0) / 2, (zf + 1.0) / 2
    white = lambert("white", (0.8, 0.8, 0.8))
    blue = lambert("blue", (0.2, 0.33, 0.65))
    copper = ggx("copper_ggx", (0.95, 0.64, 0.54), 0.1)
    steel = ggx("steel_ggx", (0.75, 0.75, 0.75), 0.09)
    silver = ggx("silver_ggx", (0.9, 0.9, 0.9), 0.02)
    g.mesh("floor", quad(v3(0, -1, zc), v3(0, 0, hz), v3(1, 0, 0)), steel)
    g.mesh("ceiling", quad(v3(0, 1, zc), v3(1, 0, 0), v3(0, 0, hz)), white)
    g.mesh("back", quad(v3(0, 0, -1), v3(1, 0, 0), v3(0, 1, 0)), white)
    g.mesh("front", quad(v3(0, 0, zf), v3(0, 1, 0), v3(1, 0, 0)), white)
    g.mesh("left_wall", quad(v3(-1, 0, zc), v3(0, 1, 0), v3(0, 0, hz)), copper)
    g.mesh("right_wall", quad(v3(1, 0, zc), v3(0, 0, hz), v3(0, 1, 0)), blue)
    # the light hugs the back-left corner of the ceiling, 2 cm from both walls
    g.mesh("light", quad(v3(-0.73, 0.995, -0.73), v3(0.25, 0, 0), v3(0, 0, 0.25)),
           emitter("light", (1.0, 0.9, 0.78), 12.0))
    # a Lambertian block in the corner under the light (sunk 1 cm into both walls and the floor)
    g.mesh("block", box(v3(-1.01, -1.01, -1.01), v3(-0.5, -0.3, -0.55)), white)
    # a sharp GGX box standing free on the glossy floor
    cube = box(v3(-0.22, -1.0, -0.22), v3(0.22, -0.5, 0.22))
    g.mesh("silver_box", transform(cube, rot_y(-30), t=v3(0.38, 0, 0.05)), silver)
    g.set_camera(v3(0, 0.3, 3.9), v3(0, -0.15, 0), math.degrees(0.6860487863861751))
    return g


def glass_ball():
    g = Gltf("glass-ball",
             "A smooth glass ball of 20 480 flat triangles on an open floor before a wall, with a "
             "box beside it, under one point light: a scene of real mesh density, where traversal "
             "costs more than shading (issue 12's own scene).")
    g.mesh("floor", quad(v3(0, 0, 0), v3(0, 0, 3.0), v3(3.0, 0, 0)), lambert("floor", (0.6, 0.6, 0.6)))
    g.mesh("wall", quad(v3(0, 1.5, -1.5), v3(3.0, 0, 0), v3(0, 1.5, 0)), lambert("wall", (0.7, 0.7, 0.7)))
    cube = box(v3(-0.3, 0, -0.3), v3(0.3, 0.6, 0.3))
    g.mesh("box", transform(cube, rot_y(25), t=v3(-0.8, 0, -0.4)), lambert("box", (0.7, 0.35, 0.25)))
    # 1 mm above the floor, as lamp-caustic's sphere: no triangle of the ball touches the floor's
    g.mesh("glass_ball", icosphere(v3(0.3, 0.501, 0.0), 0.5, 5), glass("glass"))
    g.point_light("lamp", v3(0.8, 2.2, 1.2), (1.0, 1.0, 1.0), 8.0)
    g.set_camera(v3(0, 1.0, 3.2), v3(0, 0.45, 0), 40.0)
    return g


SCENES = {"veach-mis": veach_mis, "door": door, "lamp-caustic": lamp_caustic,
          "glossy-corner": glossy_corner}
# Written only when named: 2 MB of glTF that the traversal benchmark writes to a temporary
# folder itself (`bidirlab bench --embree`), so it stays out of assets/.
ON_DEMAND = {"glass-ball": glass_ball}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help=f"scenes to write (default all: {', '.join(SCENES)}; "
                    f"on demand only: {', '.join(ON_DEMAND)})")
    ap.add_argument("-o", "--out", default=os.path.join(REPO, "assets"), help="output folder")
    args = ap.parse_args()
    known = {**SCENES, **ON_DEMAND}
    for name in args.names or SCENES:
        if name not in known:
            sys.exit(f"unknown scene {name!r}; known: {', '.join(known)}")
        g = known[name]()
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, f"{name}.gltf")
        with open(path, "w", newline="\n") as f:
            f.write(g.to_json())
        print(f"{path}: {g.triangles()} triangles, {len(g.materials)} materials, "
              f"{len(g.lights)} point lights")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Write smallvcm-box.gltf: SmallVCM's default Cornell box as a bidirlab glTF scene.

The facts (corner coordinates, reflectances, light radiance, camera) are those of
SmallVCM's `Scene::LoadCornellBox` with `Scene::kDefault` (ceiling light box, small mirror
ball, small glass ball, diffuse floor). The scene is laid out the way
`/work/shared/SCENES.md` asks for: +Y up, meters, flat triangles, materials by its
metallic-roughness mapping, a one-sided emissive quad. See README.md beside this file for
the mapping of each convention and the comparison against SmallVCM's own render.

SmallVCM's world is +Z up; it is turned into glTF's +Y up by the rotation
(x, y, z) -> (x, z, -y) (a -90 degree turn about +X), baked into the vertices and the
camera node. Triangles keep SmallVCM's vertex order, so each face's counter-clockwise
normal is the normal SmallVCM uses (all of them face into the room).

Usage: python3 make_scene.py [-o smallvcm-box.gltf] [--subdivisions 5]
Python 3 and numpy only.
"""

import argparse
import base64
import json
import math
import os
import sys

import numpy as np

# ---------------------------------------------------------------------------
# Scene facts, in SmallVCM's own frame (+Z up, camera looking along +Y), meters.

# Corners of the box. Index k is corner k of SmallVCM's table: 0..3 at y = +1.30455
# (the back wall), 4..7 at y = -1.25549 (the open front); 0, 1, 4, 5 on the floor.
BOX = np.array([
    [-1.27029, 1.30455, -1.28002],
    [1.28975, 1.30455, -1.28002],
    [1.28975, 1.30455, 1.28002],
    [-1.27029, 1.30455, 1.28002],
    [-1.27029, -1.25549, -1.28002],
    [1.28975, -1.25549, -1.28002],
    [1.28975, -1.25549, 1.28002],
    [-1.27029, -1.25549, 1.28002],
])

# The light box hanging from the ceiling: 0.5 x 0.5 m, 2 cm deep; 0..3 at y = +0.25,
# 4..7 at y = -0.25; 0, 1, 4, 5 on its bottom (the emitter), 2, 3, 6, 7 at the ceiling.
LIGHT_BOX = np.array([
    [-0.25, 0.25, 1.26002],
    [0.25, 0.25, 1.26002],
    [0.25, 0.25, 1.28002],
    [-0.25, 0.25, 1.28002],
    [-0.25, -0.25, 1.26002],
    [0.25, -0.25, 1.26002],
    [0.25, -0.25, 1.28002],
    [-0.25, -0.25, 1.28002],
])

# Diffuse reflectances (SmallVCM materials 5, 3, 4).
WHITE = (0.803922, 0.803922, 0.803922)
GREEN = (0.156863, 0.803922, 0.172549)
RED = (0.803922, 0.152941, 0.152941)
# The light's emitted radiance, W/(sr m^2), the same in R, G and B; one-sided, downwards.
LIGHT_RADIANCE = 25.03329895614464
MIRROR_REFLECTANCE = (1.0, 1.0, 1.0)
GLASS_IOR = 1.6
SMALL_RADIUS = 0.5

# Camera: position, forward and (approximate) up vector; 45 degree field of view across
# the image width and, with square images, the height too.
CAM_POS = (-0.0439815, -4.12529, 0.222539)
CAM_FORWARD = (0.00688625, 0.998505, -0.0542161)
CAM_UP = (3.73896e-4, 0.0542148, 0.998529)
FOV_DEG = 45.0

# Faces as SmallVCM lists them: (name, corner table, corner triples, material).
WALLS = [
    ("floor", "box", [(0, 4, 5), (5, 1, 0)], "white"),
    ("back_wall", "box", [(0, 1, 2), (2, 3, 0)], "white"),
    ("ceiling", "box", [(2, 6, 7), (7, 3, 2)], "white"),
    ("left_wall_green", "box", [(3, 7, 4), (4, 0, 3)], "green"),
    ("right_wall_red", "box", [(1, 5, 6), (6, 2, 1)], "red"),
    ("light_box_sides", "light", [(0, 2, 1), (2, 0, 3),    # +y side
                                  (3, 4, 7), (4, 3, 0),    # -x side
                                  (1, 6, 5), (6, 1, 2),    # +x side
                                  (4, 5, 6), (6, 7, 4)],   # -y side
     "white"),
    ("light", "light", [(0, 5, 4), (5, 0, 1)], "light"),
]


def sphere_centres():
    """Centres of the two small balls, resting on the floor, 2/7 of the box width in
    from the left and the right wall, half way between back and front."""
    b = BOX.astype(np.float32)
    up = np.array([0.0, 0.0, SMALL_RADIUS], dtype=np.float32)
    left = (b[0] + b[4]) * np.float32(0.5) + up
    right = (b[1] + b[5]) * np.float32(0.5) + up
    step = np.float32(2.0) * (right[0] - left[0]) / np.float32(7.0)
    mirror = left + np.array([step, 0, 0], dtype=np.float32)
    glass = right - np.array([step, 0, 0], dtype=np.float32)
    return mirror.astype(np.float64), glass.astype(np.float64)


def to_gltf(v):
    """SmallVCM's +Z-up frame to glTF's +Y-up frame: (x, y, z) -> (x, z, -y)."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[..., 0], v[..., 2], -v[..., 1]], axis=-1)


# ---------------------------------------------------------------------------
# Geometry helpers.

def icosphere(subdivisions):
    """Unit icosphere, counter-clockwise seen from outside: 20 * 4^n triangles."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
             (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
             (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
             (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
             (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        midpoint = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in midpoint:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                midpoint[key] = len(verts) - 1
            return midpoint[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    v = np.array(verts)
    f = np.array(faces, dtype=np.uint32)
    # All faces must face outwards.
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, tri.mean(axis=1)) > 0), "icosphere winding"
    return v, f


def face_normals(p, f):
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def check_orientation(name, p, f, inside_of=None, outside_of=None):
    """Each face's CCW normal must point towards `inside_of` (room walls) or away from
    `outside_of` (the light box's sides)."""
    n = face_normals(p, f)
    c = p[f].mean(axis=1)
    if inside_of is not None:
        ok = np.einsum("ij,ij->i", n, inside_of - c) > 0
    else:
        ok = np.einsum("ij,ij->i", n, c - outside_of) > 0
    if not np.all(ok):
        sys.exit(f"{name}: a face's normal points the wrong way")


# ---------------------------------------------------------------------------
# glTF writer.

class Builder:
    def __init__(self):
        self.blob = bytearray()
        self.views = []
        self.accessors = []

    def _view(self, data, target):
        while len(self.blob) % 4:
            self.blob += b"\0"
        self.views.append({"buffer": 0, "byteOffset": len(self.blob),
                           "byteLength": len(data), "target": target})
        self.blob += data
        return len(self.views) - 1

    def vec3(self, a, with_bounds):
        a = np.ascontiguousarray(a, dtype="<f4")
        acc = {"bufferView": self._view(a.tobytes(), 34962), "componentType": 5126,
               "count": len(a), "type": "VEC3"}
        if with_bounds:
            acc["min"] = [float(x) for x in a.min(axis=0)]
            acc["max"] = [float(x) for x in a.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def indices(self, f):
        f = np.ascontiguousarray(f, dtype="<u4").reshape(-1)
        self.accessors.append({"bufferView": self._view(f.tobytes(), 34963),
                               "componentType": 5125, "count": len(f),
                               "type": "SCALAR"})
        return len(self.accessors) - 1


def quaternion_from_matrix(m):
    """Unit quaternion [x, y, z, w] of a rotation matrix (columns = rotated axes)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return [float(c) for c in q]


def camera_node():
    """SmallVCM's camera as a glTF camera node (looks down local -Z, +Y up)."""
    fwd = np.array(CAM_FORWARD) / np.linalg.norm(CAM_FORWARD)
    right = np.cross(CAM_UP, -fwd)
    right /= np.linalg.norm(right)
    up = np.cross(-fwd, right)
    rot = np.stack([to_gltf(right), to_gltf(up), to_gltf(-fwd)], axis=1)
    assert abs(np.linalg.det(rot) - 1.0) < 1e-9
    return {"name": "camera", "camera": 0,
            "translation": [float(x) for x in to_gltf(CAM_POS)],
            "rotation": quaternion_from_matrix(rot)}


def material(name, rgb):
    return {"name": name, "doubleSided": True,
            "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0],
                                     "metallicFactor": 0.0, "roughnessFactor": 1.0}}


def build(subdivisions):
    materials = [
        material("white", WHITE),
        material("green", GREEN),
        material("red", RED),
        {"name": "light", "doubleSided": False,
         "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0],
                                  "metallicFactor": 0.0, "roughnessFactor": 1.0},
         "emissiveFactor": [1.0, 1.0, 1.0],
         "extensions": {"KHR_materials_emissive_strength":
                        {"emissiveStrength": LIGHT_RADIANCE}}},
        {"name": "mirror",
         "pbrMetallicRoughness": {"baseColorFactor": [*MIRROR_REFLECTANCE, 1.0],
                                  "metallicFactor": 1.0, "roughnessFactor": 0.0}},
        {"name": "glass",
         "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                  "metallicFactor": 0.0, "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                        "KHR_materials_ior": {"ior": GLASS_IOR}}},
    ]
    mat_index = {m["name"]: i for i, m in enumerate(materials)}

    b = Builder()
    meshes, nodes = [], []
    room_centre = BOX.mean(axis=0)
    box_centre = LIGHT_BOX.mean(axis=0)

    for name, table, tris, mat in WALLS:
        corners = BOX if table == "box" else LIGHT_BOX
        f = np.array(tris, dtype=np.uint32)
        used = sorted(set(f.reshape(-1)))
        remap = {c: i for i, c in enumerate(used)}
        p = corners[used]
        f = np.vectorize(remap.get)(f).astype(np.uint32)
        if table == "box":
            check_orientation(name, p, f, inside_of=room_centre)
        elif name == "light":
            if not np.all(face_normals(p, f)[:, 2] < -0.999):
                sys.exit("the light must face down (-Z in SmallVCM's frame)")
        else:
            check_orientation(name, p, f, outside_of=box_centre)
        # Every quad's triangles share one plane, so each vertex gets the face normal.
        n = face_normals(p, f)
        vn = np.zeros_like(p)
        for tri, fn in zip(f, n):
            vn[tri] = fn
        prim = {"attributes": {"POSITION": b.vec3(to_gltf(p), True),
                               "NORMAL": b.vec3(to_gltf(vn), False)},
                "indices": b.indices(f), "material": mat_index[mat], "mode": 4}
        meshes.append({"name": name, "primitives": [prim]})
        nodes.append({"name": name, "mesh": len(meshes) - 1})

    unit_v, unit_f = icosphere(subdivisions)
    mirror_c, glass_c = sphere_centres()
    for name, centre, mat in (("mirror_ball", mirror_c, "mirror"),
                              ("glass_ball", glass_c, "glass")):
        p = centre + SMALL_RADIUS * unit_v
        # No NORMAL attribute: flat shading with each triangle's own normal (glTF 2.0,
        # meshes without normals).
        prim = {"attributes": {"POSITION": b.vec3(to_gltf(p), True)},
                "indices": b.indices(unit_f), "material": mat_index[mat], "mode": 4}
        meshes.append({"name": name, "primitives": [prim]})
        nodes.append({"name": name, "mesh": len(meshes) - 1})

    nodes.append(camera_node())

    doc = {
        "asset": {"version": "2.0", "generator": "bidirlab bench/smallvcm/make_scene.py"},
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_ior",
                           "KHR_materials_transmission"],
        "extras": {
            "resolution": [256, 256],
            "units": "meters",
            "source": "SmallVCM Scene::LoadCornellBox(kDefault): ceiling light box, "
                      "small mirror ball, small glass ball, diffuse floor",
            "from_smallvcm_frame": "(x, y, z) -> (x, z, -y): SmallVCM is +Z up",
            "camera_target": [float(x) for x in to_gltf(
                np.array(CAM_POS) + 4.0 * np.array(CAM_FORWARD))],
        },
        "scene": 0,
        "scenes": [{"name": "smallvcm-box", "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "cameras": [{"name": "camera", "type": "perspective",
                     "perspective": {"yfov": math.radians(FOV_DEG), "aspectRatio": 1.0,
                                     "znear": 0.01}}],
        "meshes": meshes,
        "materials": materials,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.blob),
                     "uri": "data:application/octet-stream;base64,"
                            + base64.b64encode(bytes(b.blob)).decode("ascii")}],
    }
    return doc, len(unit_f)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", default=os.path.join(here, "smallvcm-box.gltf"))
    ap.add_argument("--subdivisions", type=int, default=5,
                    help="icosphere subdivisions (5 = 20480 triangles a ball)")
    args = ap.parse_args()
    doc, per_ball = build(args.subdivisions)
    with open(args.output, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    mirror_c, glass_c = sphere_centres()
    print(f"wrote {args.output}: {per_ball} triangles a ball, "
          f"mirror ball at {to_gltf(mirror_c).round(5).tolist()}, "
          f"glass ball at {to_gltf(glass_c).round(5).tolist()} (glTF frame)")


if __name__ == "__main__":
    main()

//! Watertightness: rays aimed exactly at the shared edges and vertices of closed meshes, from
//! inside them, must hit something. A ray that passes between two triangles sharing an edge is
//! a light leak (a sky pixel through a closed box, a shadow ray that misses its blocker), and
//! such rays are not rare: every mesh exporter shares vertices, and a camera ray through a
//! pixel centre meets an edge of a regular grid exactly.

use super::*;
use crate::math::{icosphere, IndexedMesh};
use crate::sampler::Pcg32;
use glam::Vec2;

/// Origins per mesh placement: enough for 10⁶ rays in all.
const ROUNDS: usize = 18;

/// The shared-edge and placement helpers of these tests.
trait ClosedMesh {
    fn edges(&self) -> Vec<(usize, usize)>;
    fn placed(&self, scale: f32, offset: Vec3) -> Vec<Vec3>;
}

impl ClosedMesh for IndexedMesh {
    /// The unique edges (each shared by two faces in a closed mesh).
    fn edges(&self) -> Vec<(usize, usize)> {
        let mut edges: Vec<(usize, usize)> = self
            .faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        edges
    }

    fn placed(&self, scale: f32, offset: Vec3) -> Vec<Vec3> {
        self.vertices.iter().map(|&v| v * scale + offset).collect()
    }
}

/// The cube [−1, 1]³ with each face cut into an n × n grid of quads, two triangles each:
/// axis-aligned edges and vertices in the face planes, the cases a ray through a pixel centre
/// or along an axis meets exactly.
fn gridded_cube(n: usize) -> IndexedMesh {
    let mut vertices = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut faces = Vec::new();
    let mut vertex = |p: Vec3, vertices: &mut Vec<Vec3>| {
        let key = (p * 1024.0).round().as_ivec3().to_array();
        *index.entry(key).or_insert_with(|| {
            vertices.push(p);
            vertices.len() - 1
        })
    };
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let point = |i: usize, j: usize| {
                let (u, v) = (
                    -1.0 + 2.0 * i as f32 / n as f32,
                    -1.0 + 2.0 * j as f32 / n as f32,
                );
                let mut p = [0.0; 3];
                p[axis] = side;
                p[(axis + 1) % 3] = u;
                p[(axis + 2) % 3] = v;
                Vec3::from_array(p)
            };
            for i in 0..n {
                for j in 0..n {
                    let q = [
                        vertex(point(i, j), &mut vertices),
                        vertex(point(i + 1, j), &mut vertices),
                        vertex(point(i + 1, j + 1), &mut vertices),
                        vertex(point(i, j + 1), &mut vertices),
                    ];
                    faces.push([q[0], q[1], q[2]]);
                    faces.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    IndexedMesh { vertices, faces }
}

/// Two cones of `n` thin triangles base to base: the apexes are vertices shared by n
/// triangles, the worst case for a test that decides a vertex hit by rounding.
fn double_fan(n: usize) -> IndexedMesh {
    let mut vertices = vec![Vec3::Y, -Vec3::Y];
    for k in 0..n {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        vertices.push(Vec3::new(a.cos(), 0.0, a.sin()));
    }
    let ring = |k: usize| 2 + k % n;
    let faces = (0..n)
        .flat_map(|k| [[0, ring(k), ring(k + 1)], [1, ring(k + 1), ring(k)]])
        .collect();
    IndexedMesh { vertices, faces }
}

fn triangles_of(mesh: &IndexedMesh, positions: &[Vec3]) -> Vec<Triangle> {
    mesh.faces
        .iter()
        .map(|f| Triangle {
            p: [positions[f[0]], positions[f[1]], positions[f[2]]],
            n: [Vec3::Y; 3],
            uv: [Vec2::ZERO; 3],
            material: 0,
        })
        .collect()
}

/// Rays from inside each closed (convex) mesh aimed at its vertices and at points on its
/// shared edges, at three scales and three offsets each: every one must hit, through the fast
/// query (decoded boxes or compressed nodes) and the portable one, and all three must find the
/// same hit to the bit. With this triangle test under obvhs's compressed-node box test, 3 366 of
/// the 1 080 540 rays escaped (every one in the box test); with boxes widened by an ulp of the
/// plane alone, one did.
#[test]
fn rays_at_shared_edges_and_vertices_never_escape_closed_meshes() {
    let meshes = [
        ("icosphere", icosphere(3)),
        ("gridded cube", gridded_cube(6)),
        ("double fan", double_fan(96)),
    ];
    let mut rng = Pcg32::new(2013, 7);
    let (mut rays, mut escapes, mut disagreements) = (0u64, 0u64, 0u64);
    let mut first_escape = None;
    for (name, mesh) in &meshes {
        let edges = mesh.edges();
        for scale in [1e-3f32, 1.0, 1e3] {
            for offset in [
                Vec3::ZERO,
                Vec3::new(3.7, -1.3, 0.6),
                Vec3::new(-40.0, 25.0, 90.0),
            ] {
                let offset = offset * scale;
                let positions = mesh.placed(scale, offset);
                let triangles = triangles_of(mesh, &positions);
                let accel = Accel::build(&triangles);
                assert_eq!(accel.triangle_count(), mesh.faces.len());
                // The same tree without its decoded boxes: the fast path of large scenes.
                let mut compressed = Accel::build(&triangles);
                assert!(!compressed.wide.is_empty());
                compressed.wide.clear();
                let mut shoot = |origin: Vec3, target: Vec3| {
                    let dir = (target - origin).normalize();
                    let fast = accel.intersect(origin, dir, f32::INFINITY, NO_TRIANGLE);
                    let portable = accel.query_portable::<false>(
                        origin,
                        dir,
                        f32::INFINITY,
                        [NO_TRIANGLE; 2],
                        &every_hit,
                    );
                    let fast_compressed =
                        compressed.intersect(origin, dir, f32::INFINITY, NO_TRIANGLE);
                    let blocked = accel.occluded(origin, dir, f32::MAX, NO_TRIANGLE, NO_TRIANGLE)
                        && compressed.occluded(origin, dir, f32::MAX, NO_TRIANGLE, NO_TRIANGLE);
                    rays += 1;
                    let key = |h: Option<Hit>| h.map(|h| (h.triangle, h.t, h.b1, h.b2));
                    if key(fast) != key(portable) || key(fast_compressed) != key(portable) {
                        disagreements += 1;
                    }
                    if portable.is_none() || !blocked {
                        escapes += 1;
                        first_escape.get_or_insert(format!(
                            "{name} at scale {scale}, offset {offset}: origin {origin:?}, \
                             target {target:?}"
                        ));
                    }
                };
                for round in 0..ROUNDS {
                    // Origins anywhere in the inner third of the mesh, and its centre itself
                    // (from where a cube's edge rays run along the face diagonals' planes).
                    let jitter = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                    let origin = if round == 0 {
                        offset
                    } else {
                        offset + (jitter * 2.0 - 1.0) * (scale / 3.0)
                    };
                    for &v in &positions {
                        shoot(origin, v);
                    }
                    for &(a, b) in &edges {
                        let (pa, pb) = (positions[a], positions[b]);
                        shoot(origin, (pa + pb) * 0.5);
                        shoot(origin, pa.lerp(pb, rng.next_f32()));
                    }
                }
            }
        }
    }
    eprintln!("{rays} rays at edges and vertices: {escapes} escaped, {disagreements} fast/portable disagreements");
    assert!(rays >= 1_000_000, "only {rays} rays");
    assert_eq!(
        escapes,
        0,
        "first escape: {}",
        first_escape.unwrap_or_default()
    );
    assert_eq!(disagreements, 0);
}

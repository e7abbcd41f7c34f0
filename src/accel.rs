//! Closest-hit and shadow (any-hit) queries over an obvhs compressed wide BVH (CWBVH,
//! Ylitie et al. 2017), built in parallel with PLOC.
//!
//! Robustness without light leaks or acne: rays leave a surface from a point pushed off along
//! the geometric normal by a few ulps of its magnitude ([`offset_origin`]), and every query skips
//! the triangle it starts on (a flat triangle can never be hit again by a ray leaving it); shadow
//! rays also skip the triangle they end on, so no end-point offset is needed.

use crate::scene::Triangle;
use glam::{UVec2, Vec3, Vec3A};
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use obvhs::rt_triangle::RtTriangle;
use obvhs::BvhBuildParams;
use std::time::Duration;

/// The largest decoded-node array worth keeping (see `Accel::build`): a few MiB, about what
/// stays in this machine's caches.
const WIDE_NODES_MAX_BYTES: usize = 4 << 20;

/// No triangle: used where a ray starts at the camera or at a punctual light.
pub const NO_TRIANGLE: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub triangle: u32,
    /// Barycentric weights of vertices 1 and 2 (vertex 0 gets 1 − b1 − b2).
    pub b1: f32,
    pub b2: f32,
}

pub struct Accel {
    bvh: CwBvh,
    /// Each node's eight child boxes decoded to f32 (conservatively rounded), for the AVX2
    /// node test: the same tree and traversal order, without unpacking bytes per visit.
    wide: Vec<wide::WideNode>,
    /// Triangles in BVH leaf order, ready for Möller–Trumbore.
    tris: Vec<PackedTriangle>,
}

/// A triangle laid out for intersection (the layout of madmann91's `bvh`, as obvhs's
/// `RtTriangle`), carrying its scene index in what would be padding.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct PackedTriangle {
    v0: Vec3A,
    /// v0 − v1
    e1: Vec3A,
    /// v2 − v0
    e2: Vec3A,
    /// e1 × e2 (minus the geometric normal, unnormalised)
    ng: Vec3,
    id: u32,
}

impl PackedTriangle {
    fn new(t: &RtTriangle, id: u32) -> Self {
        PackedTriangle {
            v0: t.v0,
            e1: t.e1,
            e2: t.e2,
            ng: t.ng.into(),
            id,
        }
    }

    /// Möller–Trumbore ("Fast, Minimum Storage Ray/Triangle Intersection", 1997): the hit's
    /// distance and its barycentric weights of vertices 1 and 2, if within (0, t_max).
    #[inline(always)]
    fn intersect(&self, ray: &Ray) -> Option<(f32, f32, f32)> {
        let ng = Vec3A::from(self.ng);
        let c = self.v0 - ray.origin;
        let r = ray.direction.cross(c);
        let inv_det = 1.0 / ng.dot(ray.direction);
        let u = r.dot(self.e2) * inv_det;
        let v = r.dot(self.e1) * inv_det;
        let w = 1.0 - u - v;
        // One sign test for all three (a −0.0 counts as outside, as in obvhs).
        let outside = (u.to_bits() | v.to_bits() | w.to_bits()) & 0x8000_0000 != 0;
        if outside || inv_det == 0.0 || !inv_det.is_finite() {
            return None;
        }
        let t = ng.dot(c) * inv_det;
        (t > 0.0 && t < ray.tmax).then_some((t, u, v))
    }
}

impl Accel {
    /// Builds over every triangle with a non-zero, finite area (degenerate ones cannot be hit).
    pub fn build(triangles: &[Triangle]) -> Self {
        let mut ids: Vec<u32> = Vec::with_capacity(triangles.len());
        let mut build_tris = Vec::with_capacity(triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            let a = t.area();
            if a > 0.0 && a.is_finite() && t.p.iter().all(|p| p.is_finite()) {
                ids.push(i as u32);
                build_tris.push(obvhs::triangle::Triangle {
                    v0: t.p[0].into(),
                    v1: t.p[1].into(),
                    v2: t.p[2].into(),
                });
            }
        }
        if build_tris.is_empty() {
            return Accel {
                bvh: CwBvh::default(),
                wide: Vec::new(),
                tris: Vec::new(),
            };
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &build_tris,
            build_params(build_tris.len()),
            &mut Duration::default(),
        );
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| {
                PackedTriangle::new(&RtTriangle::from(&build_tris[i as usize]), ids[i as usize])
            })
            .collect();
        // Decoded nodes are 192 bytes against the compressed 80: faster while they stay in
        // cache (cornell-box: +7% samples/s), slower once they do not (a million triangles:
        // −12% rays/s). Past this size the compressed nodes are tested directly.
        let wide =
            if bvh.nodes.len() * std::mem::size_of::<wide::WideNode>() <= WIDE_NODES_MAX_BYTES {
                bvh.nodes.iter().map(wide::WideNode::decode).collect()
            } else {
                Vec::new()
            };
        Accel { bvh, wide, tris }
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// The closest hit along `origin + t·dir`, t in (0, t_max), ignoring triangle `skip`.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32, skip: u32) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2_fma() {
            // SAFETY: the processor has AVX2 and FMA (checked just above).
            return unsafe { self.intersect_avx2(origin, dir, t_max, skip) };
        }
        self.intersect_impl(origin, dir, t_max, skip)
    }

    /// True when something blocks `origin + t·dir` for t in (0, t_max), ignoring the triangles
    /// the segment starts and ends on.
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32, skip_a: u32, skip_b: u32) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2_fma() {
            // SAFETY: the processor has AVX2 and FMA (checked just above).
            return unsafe { self.occluded_avx2(origin, dir, t_max, skip_a, skip_b) };
        }
        self.occluded_impl(origin, dir, t_max, skip_a, skip_b)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn intersect_avx2(&self, origin: Vec3, dir: Vec3, t_max: f32, skip: u32) -> Option<Hit> {
        if self.wide.is_empty() {
            return self.intersect_impl(origin, dir, t_max, skip);
        }
        let setup = wide::RaySetup::new(origin, dir);
        self.intersect_with(origin, dir, t_max, skip, |node, ray, oct| {
            // A closure inside a `target_feature` function has its features: the call is safe.
            wide::hit_mask(self.wide_node(node), node, &setup, ray.tmax, oct)
        })
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn occluded_avx2(&self, origin: Vec3, dir: Vec3, t_max: f32, skip_a: u32, skip_b: u32) -> bool {
        if self.wide.is_empty() {
            return self.occluded_impl(origin, dir, t_max, skip_a, skip_b);
        }
        let setup = wide::RaySetup::new(origin, dir);
        self.occluded_with(origin, dir, t_max, skip_a, skip_b, |node, ray, oct| {
            // A closure inside a `target_feature` function has its features: the call is safe.
            wide::hit_mask(self.wide_node(node), node, &setup, ray.tmax, oct)
        })
    }

    /// The decoded twin of `node`, which must be an element of `self.bvh.nodes`.
    #[inline(always)]
    fn wide_node(&self, node: &CwBvhNode) -> &wide::WideNode {
        let index = (node as *const CwBvhNode as usize - self.bvh.nodes.as_ptr() as usize)
            / std::mem::size_of::<CwBvhNode>();
        &self.wide[index]
    }

    #[inline(always)]
    fn intersect_impl(&self, origin: Vec3, dir: Vec3, t_max: f32, skip: u32) -> Option<Hit> {
        self.intersect_with(origin, dir, t_max, skip, |node, ray, oct| {
            node.intersect_ray(ray, oct)
        })
    }

    #[inline(always)]
    fn occluded_impl(&self, origin: Vec3, dir: Vec3, t_max: f32, skip_a: u32, skip_b: u32) -> bool {
        self.occluded_with(origin, dir, t_max, skip_a, skip_b, |node, ray, oct| {
            node.intersect_ray(ray, oct)
        })
    }

    /// Closest hit, with `node_test(node, ray, octant)` giving a node's CWBVH hit mask.
    #[inline(always)]
    fn intersect_with(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: u32,
        node_test: impl Fn(&CwBvhNode, &Ray, u32) -> u32,
    ) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let mut ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, t_max);
        let mut best = u32::MAX;
        let (mut b1, mut b2) = (0.0, 0.0);
        let mut state = self.bvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            self.bvh,
            node,
            state,
            node_test(node, &ray, state.oct_inv4),
            {
                let tri = &self.tris[state.primitive_id as usize];
                if tri.id != skip {
                    if let Some((t, u, v)) = tri.intersect(&ray) {
                        ray.tmax = t;
                        best = tri.id;
                        (b1, b2) = (u, v);
                    }
                }
            }
        );
        (best != u32::MAX).then_some(Hit {
            t: ray.tmax,
            triangle: best,
            b1,
            b2,
        })
    }

    /// Any hit, with `node_test` as in [`Accel::intersect_with`].
    #[inline(always)]
    fn occluded_with(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip_a: u32,
        skip_b: u32,
        node_test: impl Fn(&CwBvhNode, &Ray, u32) -> u32,
    ) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, t_max);
        let mut state = self.bvh.new_traversal(ray.direction);
        let mut node;
        let mut blocked = false;
        'search: {
            obvhs::traverse!(
                self.bvh,
                node,
                state,
                node_test(node, &ray, state.oct_inv4),
                {
                    let tri = &self.tris[state.primitive_id as usize];
                    if tri.id != skip_a && tri.id != skip_b && tri.intersect(&ray).is_some() {
                        blocked = true;
                        break 'search;
                    }
                }
            );
        }
        blocked
    }
}

/// obvhs's "slow" preset: spatial pre-splits of large triangles (the Cornell box's walls are
/// two triangles each) and a wider PLOC search. Measured against "medium": 7% fewer
/// instructions per sample on cornell-box, 20% more rays/s on a million-triangle height field,
/// for a 1.5× longer build (2.4 s instead of 1.6 s at a million triangles, scene set-up
/// included), which a progressive renderer recovers within its first seconds.
fn build_params(_triangles: usize) -> BvhBuildParams {
    BvhBuildParams::slow_build()
}

/// Decoded CWBVH nodes and their 8-wide AVX2 box test. A CWBVH node (Ylitie et al. 2017)
/// stores its children's boxes as bytes on a per-node power-of-two grid; obvhs's CPU test
/// converts those bytes to floats at every visit, which was most of the traversal's
/// instructions. Decoding them once, rounded outwards by an ulp so no box shrinks, leaves a
/// node test of six subtractions, six multiplications and the slab comparisons for all eight
/// children at once. The hit mask it returns is obvhs's, so traversal order is unchanged.
mod wide {
    use obvhs::cwbvh::node::CwBvhNode;

    #[derive(Clone, Copy, Debug)]
    #[repr(C, align(32))]
    pub struct WideNode {
        /// Per axis, the eight children's low and high planes.
        lo: [[f32; 8]; 3],
        hi: [[f32; 8]; 3],
    }

    impl WideNode {
        pub fn decode(n: &CwBvhNode) -> Self {
            let e = n.compute_extent();
            let (p, e) = ([n.p.x, n.p.y, n.p.z], [e.x, e.y, e.z]);
            let q_lo = [n.child_min_x, n.child_min_y, n.child_min_z];
            let q_hi = [n.child_max_x, n.child_max_y, n.child_max_z];
            let mut w = WideNode {
                lo: [[0.0; 8]; 3],
                hi: [[0.0; 8]; 3],
            };
            for a in 0..3 {
                for c in 0..8 {
                    w.lo[a][c] = (p[a] + e[a] * q_lo[a][c] as f32).next_down();
                    w.hi[a][c] = (p[a] + e[a] * q_hi[a][c] as f32).next_up();
                }
            }
            w
        }
    }

    #[cfg(target_arch = "x86_64")]
    pub use x86::*;

    #[cfg(target_arch = "x86_64")]
    mod x86 {
        use super::WideNode;
        use glam::Vec3;
        use obvhs::cwbvh::node::CwBvhNode;
        use std::arch::x86_64::*;

        /// A ray's origin and reciprocal direction, broadcast to eight lanes once per ray.
        pub struct RaySetup {
            origin: [f32; 3],
            inv: [f32; 3],
            negative: [bool; 3],
        }

        impl RaySetup {
            #[inline(always)]
            pub fn new(origin: Vec3, dir: Vec3) -> Self {
                let inv = |d: f32| obvhs::ray::safe_inverse(d);
                RaySetup {
                    origin: origin.to_array(),
                    inv: [inv(dir.x), inv(dir.y), inv(dir.z)],
                    negative: [dir.x < 0.0, dir.y < 0.0, dir.z < 0.0],
                }
            }
        }

        /// The CWBVH hit mask of `node` (obvhs's encoding: internal children in the top byte,
        /// leaf primitives in the low 24 bits) for boxes entered within (0, t_max).
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        pub fn hit_mask(
            w: &WideNode,
            node: &CwBvhNode,
            r: &RaySetup,
            t_max: f32,
            oct_inv4: u32,
        ) -> u32 {
            let mut t_enter = _mm256_setzero_ps();
            let mut t_exit = _mm256_set1_ps(t_max);
            for a in 0..3 {
                // SAFETY: WideNode is 32-byte aligned and each row is eight f32s.
                let (lo, hi) = unsafe {
                    (
                        _mm256_load_ps(w.lo[a].as_ptr()),
                        _mm256_load_ps(w.hi[a].as_ptr()),
                    )
                };
                let (near, far) = if r.negative[a] { (hi, lo) } else { (lo, hi) };
                let o = _mm256_set1_ps(r.origin[a]);
                let inv = _mm256_set1_ps(r.inv[a]);
                // (plane − o)·(1/d): subtraction then product, both monotonic, so a box
                // thin as a wall keeps its entry before its exit.
                t_enter = _mm256_max_ps(t_enter, _mm256_mul_ps(_mm256_sub_ps(near, o), inv));
                t_exit = _mm256_min_ps(t_exit, _mm256_mul_ps(_mm256_sub_ps(far, o), inv));
            }
            let mut mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_exit)) as u32;
            let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
            let mut hits = 0u32;
            while mask != 0 {
                let j = mask.trailing_zeros() as u64;
                mask &= mask - 1;
                let child_bits = ((child_bits8 >> (j * 8)) & 0xff) as u32;
                let bit_index = ((bit_index8 >> (j * 8)) & 0xff) as u32;
                hits |= child_bits << bit_index;
            }
            hits
        }
    }
}

/// How far a ray origin is pushed off a surface at `p`: 16 ulps of its largest coordinate
/// (about 4× pbrt-v4's γ₇ bound on the barycentric hit point's error), plus a floor for points
/// at the origin.
#[inline]
pub fn surface_offset(p: Vec3) -> f32 {
    p.abs().max_element() * 1e-6 + 1e-9
}

/// Pushes a surface point off the surface, to the side of `n_geometric` that `dir` leaves
/// towards, by a few ulps of the point's largest coordinate: enough to clear the rounding error
/// of the barycentric hit point (pbrt-v4 §6.8.6 bounds it by γ₇ Σ|bᵢpᵢ|), and so small that
/// no light can leak through a corner where two walls meet.
#[inline]
pub fn offset_origin(p: Vec3, n_geometric: Vec3, dir: Vec3) -> Vec3 {
    let eps = surface_offset(p);
    let n = if n_geometric.dot(dir) < 0.0 {
        -n_geometric
    } else {
        n_geometric
    };
    p + n * eps
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    fn tri(p: [Vec3; 3]) -> Triangle {
        Triangle {
            p,
            n: [Vec3::Z; 3],
            uv: [Vec2::ZERO; 3],
            material: 0,
        }
    }

    #[test]
    fn barycentrics_reconstruct_the_hit_point() {
        let tris = vec![
            tri([
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(2.0, -1.0, 0.0),
                Vec3::new(-1.0, 3.0, 0.0),
            ]),
            tri([
                Vec3::new(-1.0, -1.0, -2.0),
                Vec3::new(2.0, -1.0, -2.0),
                Vec3::new(-1.0, 3.0, -2.0),
            ]),
            // Degenerate: skipped by the build, never hit.
            tri([Vec3::ZERO, Vec3::ZERO, Vec3::X]),
        ];
        let accel = Accel::build(&tris);
        assert_eq!(accel.triangle_count(), 2);
        let o = Vec3::new(0.1, 0.2, 5.0);
        let d = Vec3::new(0.01, 0.02, -1.0).normalize();
        let h = accel.intersect(o, d, f32::INFINITY, NO_TRIANGLE).unwrap();
        assert_eq!(h.triangle, 0);
        let t = &tris[0];
        let p = t.p[0] * (1.0 - h.b1 - h.b2) + t.p[1] * h.b1 + t.p[2] * h.b2;
        assert!((p - (o + d * h.t)).length() < 1e-5);
        // Skipping the first surface finds the second; both are behind a blocker test.
        let h2 = accel.intersect(o, d, f32::INFINITY, 0).unwrap();
        assert_eq!(h2.triangle, 1);
        assert!(accel.occluded(o, d, 100.0, NO_TRIANGLE, NO_TRIANGLE));
        assert!(!accel.occluded(o, d, 100.0, 0, 1));
        assert!(!accel.occluded(o, d, 4.0, NO_TRIANGLE, NO_TRIANGLE));
    }

    /// The decoded-node AVX2 test and obvhs's compressed-node test find the same hits.
    #[test]
    fn decoded_and_compressed_node_tests_agree() {
        let scene = crate::bench::height_field(40);
        let accel = &scene.accel;
        assert!(!accel.wide.is_empty());
        let rays = crate::bench::random_rays(&scene, 20_000, 9);
        let (mut hits, mut blocked) = (0, 0);
        for r in &rays {
            if r.shadow {
                let a = accel.occluded(r.origin, r.dir, r.t_max, NO_TRIANGLE, NO_TRIANGLE);
                let b = accel.occluded_impl(r.origin, r.dir, r.t_max, NO_TRIANGLE, NO_TRIANGLE);
                assert_eq!(a, b);
                blocked += a as u32;
            } else {
                let a = accel.intersect(r.origin, r.dir, r.t_max, NO_TRIANGLE);
                let b = accel.intersect_impl(r.origin, r.dir, r.t_max, NO_TRIANGLE);
                assert_eq!(a.map(|h| h.triangle), b.map(|h| h.triangle));
                hits += a.is_some() as u32;
            }
        }
        assert!(hits > 1000 && blocked > 1000, "{hits} {blocked}");
    }

    #[test]
    fn empty_scene_has_no_hits() {
        let accel = Accel::build(&[]);
        assert!(accel
            .intersect(Vec3::ZERO, Vec3::Z, 1e9, NO_TRIANGLE)
            .is_none());
        assert!(!accel.occluded(Vec3::ZERO, Vec3::Z, 1e9, NO_TRIANGLE, NO_TRIANGLE));
    }
}

//! Triangles stored eight to a block (structure of arrays) and tested eight at a time.
//!
//! A CWBVH node's leaf children own up to 24 consecutive primitives (Ylitie et al. 2017, §3),
//! and a node visit reports which of them the ray's box test let through as a 24-bit mask.
//! Each node's primitives are therefore laid out in blocks of eight lanes, so one visit costs
//! at most three 8-wide triangle tests instead of a loop over triangles.
//!
//! The test is watertight (Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection",
//! JCGT 2013): the vertices are moved into a frame where the ray runs along +z from the origin,
//! and the hit is decided by the signs of three 2D edge functions of the vertices' x and y. A
//! vertex's sheared coordinates depend on the vertex and the ray alone, so two triangles that
//! share an edge evaluate its edge function from the same two floats, in the same order, and
//! get exactly opposite values. A rounded difference of rounded products has the exact sign of
//! the exact difference of those products or is zero (rounding is monotonic), and a zero counts
//! as inside: so no ray through a shared edge or vertex can pass between the triangles.
//! Möller–Trumbore, used before, computes each triangle's barycentrics from its own edge
//! vectors, and a ray through a shared edge could be outside both by a rounding error.
//! (The paper's double-precision re-test of zero edge functions only sharpens which of the
//! triangles on an edge is reported; the closest-hit query takes either.)
//!
//! The portable test ([`closest_in_block`]) and the AVX2 one (`x86`) do the
//! same IEEE operations in the same order (no fused multiply-adds), so both find the same hits,
//! and ties in distance go to the lowest lane in both.

use glam::{DVec3, Vec3};

/// Lanes per block.
pub const LANES: usize = 8;

/// Eight triangles by their vertices, a row per coordinate. Unused lanes are all zeros: a
/// triangle with no area, which no ray can hit (its edge functions are all zero, so is its
/// determinant).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct TriangleBlock {
    /// Vertex k of each lane, `p[k][axis][lane]`.
    p: [[[f32; LANES]; 3]; 3],
    /// Scene triangle index of each lane.
    pub id: [u32; LANES],
}

impl Default for TriangleBlock {
    fn default() -> Self {
        TriangleBlock {
            p: [[[0.0; LANES]; 3]; 3],
            id: [u32::MAX; LANES],
        }
    }
}

/// A hit inside a block: the lane, the distance and the barycentric weights of vertices 1
/// and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneHit {
    pub lane: usize,
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// A ray in the watertight test's terms (Woop et al. 2013, §3): `k` = (kx, ky, kz), where kz is
/// the axis along which the direction is largest; the origin's coordinates in that order; and
/// the shear (sx, sy) that takes the direction to the z axis, with sz scaling it to unit length
/// along it.
#[derive(Clone, Copy, Debug)]
pub struct ShearedRay {
    pub k: [usize; 3],
    pub origin: [f32; 3],
    pub shear: [f32; 3],
}

impl ShearedRay {
    #[inline(always)]
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        let a = dir.abs();
        // The paper's winding swap (kx and ky exchanged where d[kz] < 0) matters only for
        // back-face culling: both faces count here. kz comes from arithmetic and the
        // permutation from indexing, not from branches: a new ray's dominant axis is a coin
        // toss for the branch predictor. Tables of four, so `& 3` leaves no bounds checks.
        let x_largest = a.x >= a.y && a.x >= a.z;
        let kz = (!x_largest) as usize * (1 + (a.y < a.z) as usize);
        const NEXT: [usize; 4] = [1, 2, 0, 0];
        let kx = NEXT[kz & 3];
        let k = [kx, NEXT[kx & 3], kz];
        let permute = |v: Vec3| {
            let v = [v.x, v.y, v.z, 0.0];
            [v[k[0] & 3], v[k[1] & 3], v[k[2] & 3]]
        };
        let d = permute(dir);
        ShearedRay {
            k,
            origin: permute(origin),
            shear: [d[0] / d[2], d[1] / d[2], 1.0 / d[2]],
        }
    }
}

impl TriangleBlock {
    /// Stores triangle `p` (scene index `id`) in `lane`.
    pub fn set(&mut self, lane: usize, p: [Vec3; 3], id: u32) {
        for (k, vertex) in p.iter().enumerate() {
            for a in 0..3 {
                self.p[k][a][lane] = vertex[a];
            }
        }
        self.id[lane] = id;
    }

    /// The watertight test on one lane: the distance and barycentrics of a hit in front of the
    /// origin (t > 0), before any t_max or lane mask.
    #[inline(always)]
    fn lane(&self, lane: usize, ray: &ShearedRay) -> Option<(f32, f32, f32)> {
        let [kx, ky, kz] = ray.k;
        let [sx, sy, sz] = ray.shear;
        // Vertex k relative to the origin, sheared: (x, y) in the ray's plane, z along the
        // axis kz (not yet scaled by sz).
        let [ox, oy, oz] = ray.origin;
        let sheared = |k: usize| {
            let z = self.p[k][kz][lane] - oz;
            (
                (self.p[k][kx][lane] - ox) - sx * z,
                (self.p[k][ky][lane] - oy) - sy * z,
                z,
            )
        };
        let (ax, ay, az) = sheared(0);
        let (bx, by, bz) = sheared(1);
        let (cx, cy, cz) = sheared(2);
        // Edge functions: u of edge BC (vertex 0's weight), v of CA, w of AB.
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let negative = u < 0.0 || v < 0.0 || w < 0.0;
        let positive = u > 0.0 || v > 0.0 || w > 0.0;
        let det = u + v + w;
        if (negative && positive) || det == 0.0 {
            return None;
        }
        let inv_det = 1.0 / det;
        // The paper scales each z by sz before this sum; scaling the sum once is the same
        // distance for two fewer products per lane.
        let t = (u * az + v * bz + w * cz) * (sz * inv_det);
        // A NaN (a non-finite vertex) fails these comparisons too.
        if !(t > 0.0) {
            return None;
        }
        let max3 = |a: f32, b: f32, c: f32| a.abs().max(b.abs()).max(c.abs());
        let bound = t_error_bound(
            [max3(ax, bx, cx), max3(ay, by, cy), max3(az, bz, cz)],
            max3(u, v, w),
            (sz * inv_det).abs(),
        );
        (t > bound || self.clearly_in_front(lane, ray)).then_some((t, v * inv_det, w * inv_det))
    }

    /// Whether the plane of the triangle in `lane` lies ahead of the ray, decided in f64: the
    /// second opinion for a hit that the error bound on t rejects. That bound (pbrt-v4 §6.8.4)
    /// is a worst case that grows with the triangle's size, about 1e-5 for a floor of six
    /// units, so a ray leaving a wall that close to the floor, heading into it, went through
    /// it: light leaked at concave corners (found against Embree, README "Traversal against
    /// Embree"). Here the origin's distance to the plane is computed from the same f32 vertices
    /// and origin with f64's 29 extra bits, and the hit counts when the ray approaches the
    /// plane from farther than `PLANE_TOLERANCE` of the origin's largest coordinate: above the
    /// rounding of any origin that lies on the plane (a camera placed in a wall, a ray leaving
    /// a coplanar neighbour), below the 1e-6 by which spawned origins are pushed off their
    /// surface ([`crate::accel::surface_offset`]), so a ray still never meets its own plane.
    /// Runs only for lanes hit within the bound (rare), the same code in both block tests.
    #[inline(never)]
    fn clearly_in_front(&self, lane: usize, ray: &ShearedRay) -> bool {
        let f64s = |v: [f32; 3]| DVec3::from_array(v.map(f64::from));
        let vertex = |k: usize| f64s(ray.k.map(|a| self.p[k][a][lane]));
        let p0 = vertex(0);
        let n = (vertex(1) - p0).cross(vertex(2) - p0);
        let origin = f64s(ray.origin);
        let distance = n.dot(origin - p0);
        // The direction in the permuted frame is (sx, sy, 1) / sz.
        let [sx, sy, sz] = ray.shear.map(f64::from);
        let approach = n.dot(DVec3::new(sx, sy, 1.0)) * sz.signum();
        let scale = origin.abs().max_element() * PLANE_TOLERANCE;
        distance * approach < 0.0 && distance * distance > scale * scale * n.length_squared()
    }
}

/// How far (relative to the origin's largest coordinate) a ray's origin must lie from a
/// triangle's plane for [`TriangleBlock::clearly_in_front`] to take a hit that the error bound
/// rejects: 2⁻²¹, about 4 f32 ulps, half of [`crate::accel::surface_offset`]'s push.
const PLANE_TOLERANCE: f64 = 1.0 / (1u64 << 21) as f64;

/// γₙ = nu / (1 − nu), u = 2⁻²⁴: the relative error bound of n rounded operations (pbrt-v4
/// §6.8.1).
const fn gamma(n: f32) -> f32 {
    n * (f32::EPSILON * 0.5) / (1.0 - n * (f32::EPSILON * 0.5))
}

/// How far below the computed distance the true one may lie (pbrt-v4 §6.8.4, "Ensuring That
/// t Is Conservatively Positive"), from the largest sheared |x|, |y| and unscaled |z| of the
/// vertices, the largest |edge function| and |sz / det|. A hit is taken only beyond it: a
/// ray starting on a triangle's plane (a camera placed in a wall) computes a distance to that
/// plane of a few ulps either side of zero, and half of its rays would hit the wall at once.
/// pbrt's bound with the z scaling moved onto the sum (γ₄ where it has γ₃).
#[inline(always)]
fn t_error_bound(max_xyz: [f32; 3], max_e: f32, abs_sz_inv_det: f32) -> f32 {
    let [x, y, z] = max_xyz;
    let dx = gamma(5.0) * (x + z);
    let dy = gamma(5.0) * (y + z);
    let de = 2.0 * (gamma(2.0) * x * y + dy * x + dx * y);
    3.0 * z * (2.0 * gamma(4.0) * max_e + de) * abs_sz_inv_det
}

/// The nearest hit in (0, t_max) among the lanes in `lanes` whose triangle is in neither
/// `skip` (the triangles a ray starts and ends on); with `ANY`, the lowest lane hit.
#[inline(always)]
pub fn closest_in_block<const ANY: bool>(
    block: &TriangleBlock,
    lanes: u32,
    ray: &ShearedRay,
    t_max: f32,
    skip: [u32; 2],
) -> Option<LaneHit> {
    let mut best: Option<LaneHit> = None;
    let mut limit = t_max;
    for lane in BitLanes(lanes) {
        if skip.contains(&block.id[lane]) {
            continue;
        }
        if let Some((t, b1, b2)) = block.lane(lane, ray) {
            if t < limit {
                limit = t;
                best = Some(LaneHit { lane, t, b1, b2 });
                if ANY {
                    break;
                }
            }
        }
    }
    best
}

/// The set bits of a mask, lowest first.
struct BitLanes(u32);

impl Iterator for BitLanes {
    type Item = usize;
    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        (self.0 != 0).then(|| {
            let lane = self.0.trailing_zeros() as usize;
            self.0 &= self.0 - 1;
            lane
        })
    }
}

#[cfg(target_arch = "x86_64")]
pub mod x86 {
    //! The block tests with AVX2: the portable arithmetic, eight lanes per instruction.
    //!
    //! Every function here is `unsafe` for one reason: the processor must have AVX2 and FMA.
    //! They are `inline(always)` rather than `target_feature` so that they melt into the
    //! AVX2 query that calls them (a `target_feature` function cannot be forced inline).

    use super::{LaneHit, ShearedRay, TriangleBlock, LANES};
    use std::arch::x86_64::*;

    /// A ray's sheared frame broadcast to eight lanes, once per query: the origin's
    /// coordinates and the shear in the order kx, ky, kz.
    pub struct RayLanes {
        k: [usize; 3],
        o: [__m256; 3],
        s: [__m256; 3],
    }

    impl RayLanes {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(ray: &ShearedRay) -> Self {
            let k = ray.k;
            let [sx, sy, sz] = ray.shear;
            let [ox, oy, oz] = ray.origin;
            RayLanes {
                k,
                o: [_mm256_set1_ps(ox), _mm256_set1_ps(oy), _mm256_set1_ps(oz)],
                s: [_mm256_set1_ps(sx), _mm256_set1_ps(sy), _mm256_set1_ps(sz)],
            }
        }
    }

    /// Vertex `k` of eight lanes relative to the ray's origin, sheared: (x, y) in the ray's
    /// frame and z unscaled, as [`TriangleBlock::lane`]'s `sheared`.
    #[inline(always)]
    unsafe fn sheared(b: &TriangleBlock, k: usize, r: &RayLanes) -> (__m256, __m256, __m256) {
        // A TriangleBlock is 32-byte aligned and each row is eight f32s at a multiple of 32
        // bytes from its start. The axes in `r.k` are 0, 1 and 2 by construction
        // (`ShearedRay::new`), so the rows are read unchecked.
        let rows = &b.p[k];
        let x = _mm256_load_ps(rows.get_unchecked(r.k[0]).as_ptr());
        let y = _mm256_load_ps(rows.get_unchecked(r.k[1]).as_ptr());
        let z = _mm256_load_ps(rows.get_unchecked(r.k[2]).as_ptr());
        let (x, y, z) = (
            _mm256_sub_ps(x, r.o[0]),
            _mm256_sub_ps(y, r.o[1]),
            _mm256_sub_ps(z, r.o[2]),
        );
        (
            _mm256_sub_ps(x, _mm256_mul_ps(r.s[0], z)),
            _mm256_sub_ps(y, _mm256_mul_ps(r.s[1], z)),
            z,
        )
    }

    /// The 2D edge function p.x·q.y − p.y·q.x on eight lanes.
    #[inline(always)]
    unsafe fn edge(px: __m256, py: __m256, qx: __m256, qy: __m256) -> __m256 {
        _mm256_sub_ps(_mm256_mul_ps(px, qy), _mm256_mul_ps(py, qx))
    }

    /// The watertight test on all eight lanes, as [`TriangleBlock::lane`] does it: the mask of
    /// lanes hit in (0, t_max), their distances and barycentrics. A lane hit within the error
    /// bound on t, which the portable test asks [`TriangleBlock::clearly_in_front`] about, is
    /// reported at t = 0 (no real hit is: they lie beyond the bound): the nearest of its block,
    /// so the query ends at once and asks the portable path (`Accel::query_avx2`). No call and
    /// no flag here: a call in the traversal loop, even one never made, cost 3–5% more
    /// instructions a query (LLVM kept fewer of the ray's values in registers).
    #[inline(always)]
    unsafe fn hits(b: &TriangleBlock, r: &RayLanes, t_max: f32) -> (u32, __m256, __m256, __m256) {
        // Helpers, not closures: a closure is not inlined into this AVX2 code reliably, and
        // an intrinsic inside one that is not becomes a call (2.2× the instructions).
        let (ax, ay, az) = sheared(b, 0, r);
        let (bx, by, bz) = sheared(b, 1, r);
        let (cx, cy, cz) = sheared(b, 2, r);
        let u = edge(cx, cy, bx, by);
        let v = edge(ax, ay, cx, cy);
        let w = edge(bx, by, ax, ay);
        // Outside where some edge function is negative and some positive: the smallest below
        // zero and the largest above it (no NaN can arise from finite vertices and origin).
        let zero = _mm256_setzero_ps();
        let negative = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_min_ps(_mm256_min_ps(u, v), w), zero);
        let positive = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_max_ps(_mm256_max_ps(u, v), w), zero);
        let det = _mm256_add_ps(_mm256_add_ps(u, v), w);
        let t_scaled = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(u, az), _mm256_mul_ps(v, bz)),
            _mm256_mul_ps(w, cz),
        );
        let nonzero = _mm256_cmp_ps::<_CMP_NEQ_OQ>(det, zero);
        let inside = _mm256_andnot_ps(_mm256_and_ps(negative, positive), nonzero);
        // Before dividing: t = t_scaled·sz / det can lie in (0, t_max) only where t_scaled·sz
        // and det have the same sign and |t_scaled·sz| ≤ t_max·|det|. Tested loosely (the
        // slack covers the roundings of the exact test below, so no lane it would take is
        // dropped here, and the result is the same to the bit), this lets blocks with no
        // candidate lane, most of them, skip the division, the exact test and the error bound.
        let t_det = _mm256_mul_ps(t_scaled, r.s[2]);
        let reach = _mm256_mul_ps(_mm256_set1_ps(t_max * (1.0 + 1.0 / 65536.0)), abs(det));
        let near_enough = _mm256_cmp_ps::<_CMP_LE_OQ>(abs(t_det), reach);
        let signs_differ = _mm256_movemask_ps(_mm256_xor_ps(t_det, det)) as u32;
        let candidates =
            _mm256_movemask_ps(_mm256_and_ps(inside, near_enough)) as u32 & !signs_differ;
        if candidates == 0 {
            return (0, zero, zero, zero);
        }
        let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), det);
        let t = _mm256_mul_ps(t_scaled, _mm256_mul_ps(r.s[2], inv_det));
        let in_front = _mm256_cmp_ps::<_CMP_GT_OQ>(t, zero);
        let in_range = _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(t_max));
        let ok = _mm256_and_ps(inside, _mm256_and_ps(in_front, in_range));
        let mask = _mm256_movemask_ps(ok) as u32;
        let mut t = t;
        if mask != 0 {
            // The distance's error bound, only where some lane hits.
            let bound = t_error_bound(
                [max3(ax, bx, cx), max3(ay, by, cy), max3(az, bz, cz)],
                max3(u, v, w),
                abs(_mm256_mul_ps(r.s[2], inv_det)),
            );
            t = _mm256_and_ps(t, _mm256_cmp_ps::<_CMP_GT_OQ>(t, bound));
        }
        (
            mask,
            t,
            _mm256_mul_ps(v, inv_det),
            _mm256_mul_ps(w, inv_det),
        )
    }

    #[inline(always)]
    unsafe fn abs(a: __m256) -> __m256 {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), a)
    }

    /// max(|a|, |b|, |c|) per lane, in the portable test's order.
    #[inline(always)]
    unsafe fn max3(a: __m256, b: __m256, c: __m256) -> __m256 {
        _mm256_max_ps(_mm256_max_ps(abs(a), abs(b)), abs(c))
    }

    /// [`super::t_error_bound`] on eight lanes, the same operations in the same order.
    #[inline(always)]
    unsafe fn t_error_bound(max_xyz: [__m256; 3], max_e: __m256, abs_sz_inv_det: __m256) -> __m256 {
        let [x, y, z] = max_xyz;
        let gamma5 = _mm256_set1_ps(super::gamma(5.0));
        let dx = _mm256_mul_ps(gamma5, _mm256_add_ps(x, z));
        let dy = _mm256_mul_ps(gamma5, _mm256_add_ps(y, z));
        let gxy = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(super::gamma(2.0)), x), y);
        let sum = _mm256_add_ps(
            _mm256_add_ps(gxy, _mm256_mul_ps(dy, x)),
            _mm256_mul_ps(dx, y),
        );
        let de = _mm256_mul_ps(_mm256_set1_ps(2.0), sum);
        let two_gamma4 = _mm256_mul_ps(_mm256_set1_ps(2.0), _mm256_set1_ps(super::gamma(4.0)));
        let inner = _mm256_add_ps(_mm256_mul_ps(two_gamma4, max_e), de);
        let three_z = _mm256_mul_ps(_mm256_set1_ps(3.0), z);
        _mm256_mul_ps(_mm256_mul_ps(three_z, inner), abs_sz_inv_det)
    }

    /// Lanes whose triangle is `id`.
    #[inline(always)]
    unsafe fn lanes_of(b: &TriangleBlock, id: u32) -> u32 {
        // `id` is eight u32s at a multiple of 32 bytes from the aligned block start.
        let ids = _mm256_load_si256(b.id.as_ptr() as *const __m256i);
        let eq = _mm256_cmpeq_epi32(ids, _mm256_set1_epi32(id as i32));
        _mm256_movemask_ps(_mm256_castsi256_ps(eq)) as u32
    }

    /// The AVX2 block test of a query, skipping the triangles in `skip`.
    pub struct Avx2Blocks {
        lanes: RayLanes,
        skip: [u32; 2],
    }

    impl Avx2Blocks {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(ray: &ShearedRay, skip: [u32; 2]) -> Self {
            Avx2Blocks {
                lanes: RayLanes::new(ray),
                skip,
            }
        }
    }

    impl crate::accel::BlockTest for Avx2Blocks {
        #[inline(always)]
        fn nearest<const ANY: bool>(
            &self,
            block: &TriangleBlock,
            lanes: u32,
            t_max: f32,
        ) -> Option<LaneHit> {
            // SAFETY: an Avx2Blocks exists only where the processor has AVX2 and FMA (`new`).
            unsafe { closest_in_block::<ANY>(block, lanes, &self.lanes, t_max, self.skip) }
        }
    }

    /// [`super::closest_in_block`] with AVX2, except for a hit within the error bound on t,
    /// reported at t = 0 ([`hits`]): the query must not use such an answer.
    #[inline(always)]
    pub unsafe fn closest_in_block<const ANY: bool>(
        b: &TriangleBlock,
        lanes: u32,
        r: &RayLanes,
        t_max: f32,
        skip: [u32; 2],
    ) -> Option<LaneHit> {
        let (mask, t, u, v) = hits(b, r, t_max);
        // The skipped triangles' lanes are looked up only for blocks with a hit (few).
        let mask = mask & lanes;
        if mask == 0 {
            return None;
        }
        let mask = mask & !(lanes_of(b, skip[0]) | lanes_of(b, skip[1]));
        if mask == 0 {
            return None;
        }
        let mut ts = [0.0f32; LANES];
        _mm256_storeu_ps(ts.as_mut_ptr(), t);
        // The nearest lane, ties to the lowest: the portable loop's order.
        let lane = if ANY {
            mask.trailing_zeros() as usize
        } else {
            super::BitLanes(mask)
                .reduce(|a, b| if ts[b] < ts[a] { b } else { a })
                .unwrap_or(0)
        };
        let (mut us, mut vs) = ([0.0f32; LANES], [0.0f32; LANES]);
        _mm256_storeu_ps(us.as_mut_ptr(), u);
        _mm256_storeu_ps(vs.as_mut_ptr(), v);
        Some(LaneHit {
            lane,
            t: ts[lane],
            b1: us[lane],
            b2: vs[lane],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::square_to_uniform_sphere;
    use crate::sampler::Pcg32;
    use glam::Vec2;

    /// Möller–Trumbore in f64 on one triangle's plane: an independent check of the f32 block
    /// tests. Returns (t, the smallest barycentric) where the ray meets the plane at t > 0: a
    /// hit when that barycentric is not negative.
    fn reference_hit(p: [Vec3; 3], o: Vec3, d: Vec3) -> Option<(f64, f64)> {
        let f = |v: Vec3| glam::DVec3::new(v.x as f64, v.y as f64, v.z as f64);
        let (p0, p1, p2, o, d) = (f(p[0]), f(p[1]), f(p[2]), f(o), f(d));
        let (e1, e2) = (p1 - p0, p2 - p0);
        let h = d.cross(e2);
        let det = e1.dot(h);
        if det == 0.0 {
            return None;
        }
        let s = o - p0;
        let u = s.dot(h) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        let min_b = u.min(v).min(1.0 - u - v);
        (t > 0.0).then_some((t, min_b))
    }

    /// Random blocks of triangles and rays, including rays through shared edges, skipped
    /// triangles, lane masks and distance limits.
    fn random_trials(
        mut each: impl FnMut(usize, &TriangleBlock, &[[Vec3; 3]], u32, Vec3, Vec3, f32, [u32; 2]),
    ) {
        let mut rng = Pcg32::new(5, 1);
        let mut rnd3 = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
        for trial in 0..4000 {
            let mut block = TriangleBlock::default();
            let used = 1 + trial % 8;
            let mut tris: Vec<[Vec3; 3]> = Vec::new();
            for lane in 0..used {
                let mut p = [rnd3(), rnd3(), rnd3()];
                if lane == 1 {
                    // Shares an edge with lane 0: a ray through it must hit only one.
                    p = [tris[0][1], tris[0][0], rnd3()];
                }
                block.set(lane, p, 100 + lane as u32);
                tris.push(p);
            }
            let o = rnd3() * 3.0;
            let target = if trial % 3 == 0 {
                (tris[0][0] + tris[0][1]) * 0.5
            } else {
                rnd3()
            };
            let d = if trial % 5 == 0 {
                square_to_uniform_sphere(Vec2::new(0.3, 0.7))
            } else {
                (target - o).normalize()
            };
            let lanes = if trial % 7 == 0 { 0b1010_1010 } else { 0xff };
            let skip = [
                100 + (trial % 9) as u32,
                if trial % 2 == 0 { 100 } else { u32::MAX },
            ];
            let t_max = if trial % 4 == 0 { 2.0 } else { f32::INFINITY };
            each(trial, &block, &tris, lanes, o, d, t_max, skip);
        }
    }

    /// The portable block test against f64 Möller–Trumbore triangle by triangle: the same
    /// nearest lane and distance, except where the answer hangs on rounding (the ray within
    /// 10⁻⁵ of an edge, or two lanes within 10⁻⁵ in distance), which must stay rare. This runs
    /// on every processor.
    #[test]
    fn portable_block_test_matches_f64_brute_force() {
        let (mut hits, mut close_calls) = (0, 0);
        random_trials(|trial, block, tris, lanes, o, d, t_max, skip| {
            let ray = ShearedRay::new(o, d);
            let portable = closest_in_block::<false>(block, lanes, &ray, t_max, skip);
            let any = closest_in_block::<true>(block, lanes, &ray, t_max, skip);
            assert_eq!(any.is_some(), portable.is_some(), "trial {trial}");
            let planes: Vec<(f64, f64, usize)> = (0..tris.len())
                .filter(|&l| lanes & (1 << l) != 0 && !skip.contains(&(100 + l as u32)))
                .filter_map(|l| reference_hit(tris[l], o, d).map(|(t, b)| (t, b, l)))
                .filter(|&(t, _, _)| t < t_max as f64 * (1.0 + 1e-5))
                .collect();
            let mut candidates: Vec<(f64, f64, usize)> =
                planes.iter().copied().filter(|c| c.1 >= 0.0).collect();
            candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
            let ambiguous = planes.iter().any(|c| c.1.abs() < 1e-5)
                || candidates
                    .windows(2)
                    .any(|w| w[1].0 - w[0].0 < 1e-5 * w[0].0.max(1e-3))
                || candidates
                    .first()
                    .is_some_and(|c| (c.0 - t_max as f64).abs() < 1e-5);
            if ambiguous {
                close_calls += 1;
                return;
            }
            match (portable, candidates.first()) {
                (None, None) => {}
                (Some(h), Some(&(t, _, lane))) => {
                    assert_eq!(h.lane, lane, "trial {trial}");
                    assert!(
                        ((h.t as f64) - t).abs() <= 1e-5 * t.max(1.0),
                        "trial {trial}: {} vs {t}",
                        h.t
                    );
                    hits += 1;
                }
                (a, b) => panic!("trial {trial}: portable {a:?}, f64 {b:?}"),
            }
        });
        // A third of the rays are aimed at a shared edge: those are the close calls.
        assert!(
            hits > 400 && close_calls < 1000,
            "{hits} hits, {close_calls} close calls"
        );
    }

    /// The AVX2 block test is the portable one, hit for hit: same lane, bit-identical
    /// distance and barycentrics. Skipped, and said so, where the processor has no AVX2.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn portable_and_avx2_block_tests_agree() {
        if !crate::simd::has_avx2_fma() {
            eprintln!("NOTICE: no AVX2 on this processor: the AVX2 block test is not compared (the portable one is checked by portable_block_test_matches_f64_brute_force)");
            return;
        }
        let mut hits = 0;
        let mut doubtful_trials = 0;
        random_trials(|trial, block, _, lanes, o, d, t_max, skip| {
            let ray = ShearedRay::new(o, d);
            let portable = closest_in_block::<false>(block, lanes, &ray, t_max, skip);
            let first = closest_in_block::<true>(block, lanes, &ray, t_max, skip);
            // SAFETY: the processor has AVX2 and FMA (checked above).
            let (simd, simd_first) = unsafe {
                let r = x86::RayLanes::new(&ray);
                (
                    x86::closest_in_block::<false>(block, lanes, &r, t_max, skip),
                    x86::closest_in_block::<true>(block, lanes, &r, t_max, skip),
                )
            };
            // A hit within the error bound comes at t = 0, an answer the query does not use
            // (it asks the portable test).
            if [simd, simd_first].iter().flatten().any(|h| h.t == 0.0) {
                doubtful_trials += 1;
                return;
            }
            assert_eq!(portable, simd, "trial {trial}");
            assert_eq!(first, simd_first, "trial {trial}");
            hits += portable.is_some() as u32;
        });
        assert!(doubtful_trials < 40, "{doubtful_trials} doubtful trials");
        assert!(hits > 500, "{hits}");
    }

    #[test]
    fn nearest_lane_wins_and_skips_and_limits_hold() {
        let mut block = TriangleBlock::default();
        let quad = |z: f32| {
            [
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(-1.0, 1.0, z),
            ]
        };
        block.set(3, quad(-1.0), 30);
        block.set(5, quad(0.0), 50);
        let (o, d) = (Vec3::new(-0.5, -0.5, 2.0), -Vec3::Z);
        let r = &ShearedRay::new(o, d);
        let none = [u32::MAX; 2];
        let hit = closest_in_block::<false>(&block, 0xff, r, f32::INFINITY, none).unwrap();
        assert_eq!((hit.lane, hit.t), (5, 2.0));
        let p = Vec3::new(-1.0, -1.0, 0.0) * (1.0 - hit.b1 - hit.b2)
            + Vec3::new(1.0, -1.0, 0.0) * hit.b1
            + Vec3::new(-1.0, 1.0, 0.0) * hit.b2;
        assert!((p - (o + d * hit.t)).length() < 1e-6);
        let behind =
            closest_in_block::<false>(&block, 0xff, r, f32::INFINITY, [50, u32::MAX]).unwrap();
        assert_eq!((behind.lane, behind.t), (3, 3.0));
        assert!(closest_in_block::<false>(&block, 0xff, r, 1.9, none).is_none());
        assert!(closest_in_block::<false>(&block, 0xff & !(1 << 5), r, 2.5, none).is_none());
        assert!(closest_in_block::<false>(&block, 0xff, r, 5.0, [30, 50]).is_none());
        assert!(closest_in_block::<false>(&block, 0xff, r, 5.0, [50, 30]).is_none());
        // Unused lanes (all zeros) are never hit, even when asked for.
        assert!(closest_in_block::<false>(&block, 0b1101_0111, r, f32::INFINITY, none).is_none());
    }
}

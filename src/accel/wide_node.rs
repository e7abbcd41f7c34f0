//! Decoded CWBVH nodes and their 8-wide AVX2 box test. A CWBVH node (Ylitie et al. 2017)
//! stores its children's boxes as bytes on a per-node power-of-two grid; obvhs's CPU test
//! converts those bytes to floats at every visit, which was most of the traversal's
//! instructions. Decoding them once, rounded outwards by an ulp so no box shrinks, leaves a
//! node test of six subtractions, six multiplications and the slab comparisons for all eight
//! children at once. The hit mask it returns is obvhs's, so traversal order is unchanged.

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
        origin: [__m256; 3],
        inv: [__m256; 3],
        negative: [bool; 3],
    }

    impl RaySetup {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(origin: Vec3, dir: Vec3) -> Self {
            let inv = |d: f32| _mm256_set1_ps(obvhs::ray::safe_inverse(d));
            RaySetup {
                origin: [
                    _mm256_set1_ps(origin.x),
                    _mm256_set1_ps(origin.y),
                    _mm256_set1_ps(origin.z),
                ],
                inv: [inv(dir.x), inv(dir.y), inv(dir.z)],
                negative: [dir.x < 0.0, dir.y < 0.0, dir.z < 0.0],
            }
        }
    }

    /// The decoded-box node test of a query.
    pub struct DecodedNodes<'a> {
        wide: &'a [WideNode],
        ray: RaySetup,
    }

    impl<'a> DecodedNodes<'a> {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(wide: &'a [WideNode], origin: Vec3, dir: Vec3) -> Self {
            DecodedNodes {
                wide,
                ray: RaySetup::new(origin, dir),
            }
        }
    }

    impl crate::accel::NodeTest for DecodedNodes<'_> {
        #[inline(always)]
        fn hit_mask(&self, index: usize, node: &CwBvhNode, t_max: f32, oct_inv4: u32) -> u32 {
            // SAFETY: a DecodedNodes exists only where the processor has AVX2 and FMA (`new`).
            unsafe { hit_mask(&self.wide[index], node, &self.ray, t_max, oct_inv4) }
        }
    }

    /// The CWBVH hit mask of `node` (obvhs's encoding: internal children in the top byte,
    /// leaf primitives in the low 24 bits) for boxes entered within (0, t_max).
    ///
    /// # Safety
    /// The processor must have AVX2 and FMA.
    #[inline(always)]
    pub unsafe fn hit_mask(
        w: &WideNode,
        node: &CwBvhNode,
        r: &RaySetup,
        t_max: f32,
        oct_inv4: u32,
    ) -> u32 {
        let mut t_enter = _mm256_setzero_ps();
        let mut t_exit = _mm256_set1_ps(t_max);
        for a in 0..3 {
            // WideNode is 32-byte aligned and each row is eight f32s.
            let (lo, hi) = (
                _mm256_load_ps(w.lo[a].as_ptr()),
                _mm256_load_ps(w.hi[a].as_ptr()),
            );
            let (near, far) = if r.negative[a] { (hi, lo) } else { (lo, hi) };
            // (plane − o)·(1/d): subtraction then product, both monotonic, so a box
            // thin as a wall keeps its entry before its exit.
            let (o, inv) = (r.origin[a], r.inv[a]);
            t_enter = _mm256_max_ps(t_enter, _mm256_mul_ps(_mm256_sub_ps(near, o), inv));
            t_exit = _mm256_min_ps(t_exit, _mm256_mul_ps(_mm256_sub_ps(far, o), inv));
        }
        let entered = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_exit));
        // obvhs's `get_child_and_index_bits`, one child per lane: a child's meta byte holds
        // its unary primitive count (or 1 for an internal child) in bits 5–7 and the bit it
        // lands on in bits 0–4; an internal child's bit (24 + slot) is permuted by the ray's
        // octant so the nearest child ends up highest.
        let meta = _mm256_cvtepu8_epi32(_mm_loadl_epi64(node.child_meta.as_ptr() as *const _));
        let flag = _mm256_set1_epi32(0x10);
        let inner = _mm256_cmpeq_epi32(
            _mm256_and_si256(_mm256_and_si256(meta, _mm256_slli_epi32::<1>(meta)), flag),
            flag,
        );
        let octant = _mm256_set1_epi32((oct_inv4 & 0xff) as i32);
        let bit_index = _mm256_and_si256(
            _mm256_xor_si256(meta, _mm256_and_si256(octant, inner)),
            _mm256_set1_epi32(0x1f),
        );
        let child_bits = _mm256_and_si256(_mm256_srli_epi32::<5>(meta), _mm256_set1_epi32(7));
        let bits = _mm256_and_si256(_mm256_sllv_epi32(child_bits, bit_index), entered);
        // OR of the eight lanes.
        let x = _mm_or_si128(
            _mm256_castsi256_si128(bits),
            _mm256_extracti128_si256::<1>(bits),
        );
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b0100_1110>(x));
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b1011_0001>(x));
        _mm_cvtsi128_si32(x) as u32
    }
}

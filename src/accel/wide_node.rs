//! The CWBVH node tests, conservative so that no ray misses a box its triangle lies in.
//!
//! A CWBVH node (Ylitie et al. 2017) stores its children's boxes as bytes on a per-node
//! power-of-two grid. Both tests here decode a plane as `p + e·q` (the product is exact, `e`
//! being a power of two and `q` a byte; the sum is rounded once) and then move it outwards by
//! a few ulps of the node's coordinates ([`plane_margin`]), so no decoded box is smaller than
//! the geometry it bounds. The slab test then scales each exit distance by 1 + 2γ₃ (folded into
//! the ray's exit reciprocal, [`exit_reciprocal`]), Ize's bound on the rounding of
//! `(plane − o)·(1/d)` ("Robust BVH Ray Traversal", JCGT 2013, §3), so a ray through a box's
//! corner or edge (a shared vertex of the mesh inside it) enters the box. obvhs's own test,
//! used before, is not conservative: it ignores boxes left before t = 10⁻⁴ (a triangle 0.1 mm
//! from a ray's origin in a scene in metres could not be hit) and rounds its planes to nearest,
//! and rays aimed at the shared vertices of a closed mesh passed between its leaves.
//!
//! [`WideNode`] keeps the decoded planes of as many nodes as stay in cache (every node of a
//! small tree; the top levels of a large one, renumbered to come first by
//! [`top_levels_first`]), with the bits each child sets in the hit mask: the AVX2 test then
//! costs six subtractions, six multiplications, the slab comparisons and two ANDs for all
//! eight children at once. The other nodes are decoded at each
//! visit, with the same arithmetic, so every path sees the same boxes and returns obvhs's hit
//! mask (traversal order unchanged), bit for bit.

use glam::Vec3;
use obvhs::cwbvh::node::{extract_byte64, CwBvhNode};

/// γ₃ = 3u / (1 − 3u), u = 2⁻²⁴ (pbrt-v4 §6.8.1): the relative error bound of three rounded
/// operations.
const GAMMA3: f32 = 3.0 * (f32::EPSILON * 0.5) / (1.0 - 3.0 * (f32::EPSILON * 0.5));

/// What a slab exit distance is scaled by (Ize 2013, §3.3).
const EXIT_SCALE: f32 = 1.0 + 2.0 * GAMMA3;

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct WideNode {
    /// The eight children's planes: row 2a their low planes on axis a, row 2a + 1 their high
    /// ones, so a ray picks its near and far rows by index ([`near_rows`]), not by a branch.
    planes: [[f32; 8]; 6],
    /// The bits each child sets in the node's hit mask when the ray enters its box (obvhs's
    /// `get_child_and_index_bits` worked out ahead): a leaf child its primitives' bits among
    /// the low 24, an internal child the whole top byte, of which the ray's
    /// [`hit_bits_selection`] keeps the one bit its octant puts the child on. Empty slots set
    /// none. Read by the AVX2 test only.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    hit_bits: [u32; 8],
}

// The AVX2 test loads `hit_bits` with an aligned load.
const _: () = assert!(std::mem::offset_of!(WideNode, hit_bits) % 32 == 0);

impl WideNode {
    pub fn decode(n: &CwBvhNode) -> Self {
        WideNode {
            planes: decoded_planes(n),
            hit_bits: child_hit_bits(n),
        }
    }
}

/// Node `n`'s child boxes as conservatively rounded planes, in [`WideNode::planes`]' rows.
fn decoded_planes(n: &CwBvhNode) -> [[f32; 8]; 6] {
    let e = n.compute_extent();
    let (p, e) = ([n.p.x, n.p.y, n.p.z], [e.x, e.y, e.z]);
    let q_lo = [n.child_min_x, n.child_min_y, n.child_min_z];
    let q_hi = [n.child_max_x, n.child_max_y, n.child_max_z];
    let mut planes = [[0.0; 8]; 6];
    for a in 0..3 {
        let margin = plane_margin(p[a], e[a]);
        for c in 0..8 {
            planes[2 * a][c] = (p[a] + e[a] * q_lo[a][c] as f32) - margin;
            planes[2 * a + 1][c] = (p[a] + e[a] * q_hi[a][c] as f32) + margin;
        }
    }
    planes
}

/// Node `n`'s [`WideNode::hit_bits`], from its meta bytes.
fn child_hit_bits(n: &CwBvhNode) -> [u32; 8] {
    std::array::from_fn(|c| {
        let meta = n.child_meta[c] as u32;
        if n.imask & (1 << c) != 0 {
            // obvhs gives an internal child the meta byte 0b001 (one "primitive") over bit
            // index 24 + its slot, which the octant then permutes.
            debug_assert_eq!(
                meta,
                0x20 | (24 + c as u32),
                "an internal child off its slot"
            );
            0xff00_0000
        } else {
            // A leaf's unary primitive count (bits 5–7) shifted to its first primitive's bit
            // (bits 0–4, below 24); an empty slot's meta byte is 0.
            (meta >> 5) << (meta & 0x1f)
        }
    })
}

/// Renumbers a CWBVH's nodes so that its top levels come first, breadth first, until at least
/// `top` nodes are placed; the rest keep their relative (obvhs's depth-first) order. A node's
/// internal children stay contiguous (the traversal finds a child at `child_base_idx` plus its
/// rank), so the tree, its traversal order and every hit are unchanged; what changes is which
/// nodes the first `top` indices, the decoded prefix of [`crate::accel::Accel`], hold: the
/// ones every ray visits, rather than the root and one deep subtree.
pub fn top_levels_first(nodes: &[CwBvhNode], top: usize) -> Vec<CwBvhNode> {
    const UNPLACED: u32 = u32::MAX;
    if nodes.is_empty() {
        return Vec::new();
    }
    let mut new_index = vec![UNPLACED; nodes.len()];
    let mut order: Vec<u32> = Vec::with_capacity(nodes.len());
    // Breadth first, a whole group of siblings at a time, so each group stays contiguous.
    order.push(0);
    let mut next = 0;
    while next < order.len() && order.len() < top {
        order.extend(internal_children(&nodes[order[next] as usize]));
        next += 1;
    }
    for (new, &old) in order.iter().enumerate() {
        new_index[old as usize] = new as u32;
    }
    // The rest in their old order: each group not yet placed is contiguous there and wholly
    // unplaced (groups are placed whole), so it stays contiguous.
    for (old, index) in new_index.iter_mut().enumerate() {
        if *index == UNPLACED {
            *index = order.len() as u32;
            order.push(old as u32);
        }
    }
    order
        .iter()
        .map(|&old| {
            let mut n = nodes[old as usize];
            if n.imask != 0 {
                n.child_base_idx = new_index[n.child_base_idx as usize];
            }
            n
        })
        .collect()
}

/// The indices of a node's internal children, which CWBVH keeps contiguous from
/// `child_base_idx`.
fn internal_children(n: &CwBvhNode) -> std::ops::Range<u32> {
    n.child_base_idx..n.child_base_idx + n.imask.count_ones()
}

/// The rows of [`WideNode::planes`] a ray enters the children's slabs through, one per axis:
/// the low plane (row 2a) where the direction's component is non-negative, the high one (row
/// 2a + 1) where it is negative; its exit rows are these with the low bit flipped. Chosen once
/// per ray, so a visit loads its near and far planes by index rather than branching on the
/// ray's three signs, branches the processor mispredicts at a new ray's first visits.
#[inline(always)]
fn near_rows(negative: [bool; 3]) -> [usize; 3] {
    [
        negative[0] as usize,
        2 + negative[1] as usize,
        4 + negative[2] as usize,
    ]
}

/// A ray's selection from each child's [`WideNode::hit_bits`]: all of a leaf's low 24 bits,
/// and of an internal child's top byte the bit 24 + (slot XOR octant) that obvhs's
/// octant-dependent order puts child `slot` on (nearest child highest), so the visit costs an
/// AND rather than decoding the node's meta bytes. `oct_inv4` is in obvhs's form (the octant,
/// 0–7, in every byte).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
fn hit_bits_selection(oct_inv4: u32) -> [u32; 8] {
    std::array::from_fn(|slot| (1 << (24 + (slot as u32 ^ (oct_inv4 & 7)))) | 0x00ff_ffff)
}

/// How far a node's decoded planes move outwards, relative to the largest coordinate magnitude
/// inside the node: four ulps of it (see [`plane_margin`]).
const PLANE_MARGIN: f32 = 4.0 * f32::EPSILON;

/// The margin by which node `n`'s planes on axis `a` move outwards: four ulps of the largest
/// coordinate magnitude in the node, |p| + 256·e. That covers the decoding's rounding (half
/// an ulp of the plane), obvhs's quantisation of the child box from rounded differences
/// `(min − p)/e` (an ulp), and its spatial pre-splits, whose fragment boxes are clipped from
/// the triangle in rounded arithmetic and can fall short by a rounding error of the triangle's
/// coordinates rather than the plane's: a ray aimed at a vertex at x ≈ 10⁻⁸ of a fan of thin
/// triangles (`watertight_tests.rs`) missed its box with a margin of four ulps of the plane.
#[inline(always)]
fn plane_margin(p: f32, e: f32) -> f32 {
    (p.abs() + 256.0 * e) * PLANE_MARGIN + f32::MIN_POSITIVE
}

/// The reciprocal of a direction component for the slab test. A zero gives ±f32::MAX rather
/// than ±∞, so a ray lying in a slab's plane computes t = 0 · MAX = 0, never 0 · ∞ = NaN. (obvhs's
/// `safe_inverse` clamps every |d| ≤ ε to ε, which shortens the slabs of nearly axis-parallel
/// rays: not conservative.)
#[inline(always)]
fn reciprocal(d: f32) -> f32 {
    (1.0 / (d + 0.0)).clamp(-f32::MAX, f32::MAX)
}

/// The reciprocal the slab test's exit distances are taken with: [`reciprocal`] scaled by
/// [`EXIT_SCALE`] once per ray rather than each exit distance at every visit (one dependent
/// multiplication fewer per node test). `(far − o)·fl(fl(1/d)·s)` rounds four times, as
/// `fl(fl((far − o)·fl(1/d))·s)` did (subtraction, reciprocal, product, scaling), so Ize's
/// bound still holds: s = 1 + 2γ₃ exceeds 1/(1 − u)⁴. Clamped like the reciprocal, so a zero
/// component keeps giving 0·MAX = 0 in its slab's plane, never 0·∞.
#[inline(always)]
fn exit_reciprocal(d: f32) -> f32 {
    (reciprocal(d) * EXIT_SCALE).clamp(-f32::MAX, f32::MAX)
}

/// The portable node test: every visit decodes the node as [`WideNode::decode`] does and runs
/// the slab test one child at a time, in the AVX2 test's order of operations.
pub struct PortableNodes {
    origin: Vec3,
    inv: Vec3,
    inv_exit: Vec3,
    /// [`near_rows`] of the direction.
    near: [usize; 3],
}

impl PortableNodes {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        PortableNodes {
            origin,
            inv: Vec3::new(reciprocal(dir.x), reciprocal(dir.y), reciprocal(dir.z)),
            inv_exit: Vec3::new(
                exit_reciprocal(dir.x),
                exit_reciprocal(dir.y),
                exit_reciprocal(dir.z),
            ),
            near: near_rows([dir.x < 0.0, dir.y < 0.0, dir.z < 0.0]),
        }
    }
}

impl crate::accel::NodeTest for PortableNodes {
    type Leaves = f32;

    // `c` indexes a column of every plane row and a byte of both masks alike.
    #[allow(clippy::needless_range_loop)]
    fn hit_mask(&self, _: usize, node: &CwBvhNode, t_max: f32, oct_inv4: u32) -> (u32, f32) {
        let planes = decoded_planes(node);
        let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
        let (mut mask, mut leaf_entry) = (0, f32::INFINITY);
        for c in 0..8 {
            let (mut t_enter, mut t_exit) = (0.0f32, t_max);
            for (a, &near_row) in self.near.iter().enumerate() {
                let (near, far) = (planes[near_row][c], planes[near_row ^ 1][c]);
                t_enter = t_enter.max((near - self.origin[a]) * self.inv[a]);
                t_exit = t_exit.min((far - self.origin[a]) * self.inv_exit[a]);
            }
            if t_enter <= t_exit {
                let bits = extract_byte64(child_bits8, c) << extract_byte64(bit_index8, c);
                mask |= bits;
                // A leaf child sets primitive bits, as the AVX2 test tells them apart.
                if bits & 0x00ff_ffff != 0 {
                    leaf_entry = leaf_entry.min(t_enter);
                }
            }
        }
        (mask, leaf_entry)
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::*;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{
        exit_reciprocal, hit_bits_selection, near_rows, plane_margin, reciprocal, WideNode,
    };
    use crate::accel::traverse::LeafEntry;
    use glam::Vec3;
    use obvhs::cwbvh::node::CwBvhNode;
    use std::arch::x86_64::*;

    /// A ray's origin and reciprocal direction, broadcast to eight lanes once per ray.
    pub struct RaySetup {
        origin: [__m256; 3],
        inv: [__m256; 3],
        inv_exit: [__m256; 3],
        /// [`near_rows`] of the direction.
        near: [usize; 3],
        /// The direction's octant in obvhs's form, which the traversal passes to every node
        /// test too.
        oct_inv4: u32,
        /// [`hit_bits_selection`] of that octant.
        selection: __m256i,
    }

    impl RaySetup {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(origin: Vec3, dir: Vec3) -> Self {
            let inv = |d: f32| _mm256_set1_ps(reciprocal(d));
            let oct_inv4 = crate::accel::traverse::octant_inv4(dir);
            RaySetup {
                origin: [
                    _mm256_set1_ps(origin.x),
                    _mm256_set1_ps(origin.y),
                    _mm256_set1_ps(origin.z),
                ],
                inv: [inv(dir.x), inv(dir.y), inv(dir.z)],
                inv_exit: [
                    _mm256_set1_ps(exit_reciprocal(dir.x)),
                    _mm256_set1_ps(exit_reciprocal(dir.y)),
                    _mm256_set1_ps(exit_reciprocal(dir.z)),
                ],
                near: near_rows([dir.x < 0.0, dir.y < 0.0, dir.z < 0.0]),
                oct_inv4,
                selection: _mm256_loadu_si256(hit_bits_selection(oct_inv4).as_ptr() as *const _),
            }
        }
    }

    /// The AVX2 node test of a query: over the decoded boxes of `wide` where the tree keeps
    /// them, decoding each node at its visit otherwise.
    pub struct Avx2Nodes<'a> {
        wide: &'a [WideNode],
        ray: RaySetup,
    }

    impl<'a> Avx2Nodes<'a> {
        /// # Safety
        /// The processor must have AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn new(wide: &'a [WideNode], origin: Vec3, dir: Vec3) -> Self {
            Avx2Nodes {
                wide,
                ray: RaySetup::new(origin, dir),
            }
        }
    }

    /// A node's entered children's hit bits and entry distances, lane by lane, from which
    /// [`LeafEntry::nearest`] works out the nearest leaf box only when the traversal asks.
    pub struct Avx2Leaves {
        bits: __m256i,
        t_enter: __m256,
    }

    impl LeafEntry for Avx2Leaves {
        #[inline(always)]
        fn nearest(&self) -> f32 {
            // SAFETY: an Avx2Leaves comes only from an Avx2Nodes test, which exists only
            // where the processor has AVX2 and FMA.
            unsafe {
                // A lane is an entered leaf child where it sets primitive bits (internal
                // children set the top byte only, empty and missed slots nothing).
                let none = _mm256_cmpeq_epi32(
                    _mm256_and_si256(self.bits, _mm256_set1_epi32(0x00ff_ffff)),
                    _mm256_setzero_si256(),
                );
                let t = _mm256_blendv_ps(
                    self.t_enter,
                    _mm256_set1_ps(f32::INFINITY),
                    _mm256_castsi256_ps(none),
                );
                let x = _mm_min_ps(_mm256_castps256_ps128(t), _mm256_extractf128_ps::<1>(t));
                let x = _mm_min_ps(x, _mm_movehl_ps(x, x));
                let x = _mm_min_ss(x, _mm_shuffle_ps::<0b01>(x, x));
                _mm_cvtss_f32(x)
            }
        }
    }

    impl crate::accel::NodeTest for Avx2Nodes<'_> {
        type Leaves = Avx2Leaves;

        #[inline(always)]
        fn hit_mask(
            &self,
            index: usize,
            node: &CwBvhNode,
            t_max: f32,
            oct_inv4: u32,
        ) -> (u32, Avx2Leaves) {
            // SAFETY: an Avx2Nodes exists only where the processor has AVX2 and FMA (`new`).
            unsafe {
                // No closures here: one that is not inlined turns each intrinsic in it into a
                // call.
                let r = &self.ray;
                // The decoded path selects by the ray's own octant, the compressed one by the
                // argument: the same value, from the same direction.
                debug_assert_eq!(oct_inv4, r.oct_inv4);
                if let Some(w) = self.wide.get(index) {
                    let near = [row(w, r.near[0]), row(w, r.near[1]), row(w, r.near[2])];
                    let far = [
                        row(w, r.near[0] ^ 1),
                        row(w, r.near[1] ^ 1),
                        row(w, r.near[2] ^ 1),
                    ];
                    // Aligned: a WideNode is, and so is its `hit_bits` (asserted at the struct).
                    let bits = _mm256_and_si256(
                        _mm256_load_si256(w.hit_bits.as_ptr() as *const __m256i),
                        r.selection,
                    );
                    return hits(bits, entered(near, far, r, t_max));
                }
                let (mut near, mut far) = decode(node);
                for a in 0..3 {
                    // The high plane is near where the direction is negative.
                    if r.near[a] & 1 == 1 {
                        std::mem::swap(&mut near[a], &mut far[a]);
                    }
                }
                let bits = meta_bits(node, oct_inv4);
                hits(bits, entered(near, far, r, t_max))
            }
        }
    }

    /// The hit mask and leaf entries from each child's `bits` and the slab test's
    /// `(entered lanes, entry distances)`.
    ///
    /// # Safety
    /// The processor must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn hits(bits: __m256i, (entered, t_enter): (__m256i, __m256)) -> (u32, Avx2Leaves) {
        let bits = _mm256_and_si256(bits, entered);
        (or_lanes(bits), Avx2Leaves { bits, t_enter })
    }

    /// Row `i` of a node's decoded planes; `i` is below 6 (a row of [`near_rows`] or its
    /// partner), so it is read unchecked. WideNode is 32-byte aligned and each row is eight
    /// f32s.
    #[inline(always)]
    unsafe fn row(w: &WideNode, i: usize) -> __m256 {
        _mm256_load_ps(w.planes.get_unchecked(i).as_ptr())
    }

    /// [`WideNode::decode`] with AVX2: the same products, sums and margins.
    #[inline(always)]
    unsafe fn decode(n: &CwBvhNode) -> ([__m256; 3], [__m256; 3]) {
        let e = n.compute_extent();
        let (p, e) = ([n.p.x, n.p.y, n.p.z], [e.x, e.y, e.z]);
        let q_lo = [&n.child_min_x, &n.child_min_y, &n.child_min_z];
        let q_hi = [&n.child_max_x, &n.child_max_y, &n.child_max_z];
        let (mut lo, mut hi) = ([_mm256_setzero_ps(); 3], [_mm256_setzero_ps(); 3]);
        for a in 0..3 {
            let margin = _mm256_set1_ps(plane_margin(p[a], e[a]));
            let (p, e) = (_mm256_set1_ps(p[a]), _mm256_set1_ps(e[a]));
            lo[a] = _mm256_sub_ps(_mm256_add_ps(p, _mm256_mul_ps(e, bytes(q_lo[a]))), margin);
            hi[a] = _mm256_add_ps(_mm256_add_ps(p, _mm256_mul_ps(e, bytes(q_hi[a]))), margin);
        }
        (lo, hi)
    }

    /// Eight quantised plane bytes as floats.
    #[inline(always)]
    unsafe fn bytes(q: &[u8; 8]) -> __m256 {
        _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(
            _mm_loadl_epi64(q.as_ptr() as *const _),
        ))
    }

    /// The lanes (all bits set) of the children whose slabs the ray enters through the planes
    /// `near` and leaves through `far` at a distance within (0, t_max), and each lane's entry
    /// distance.
    ///
    /// # Safety
    /// The processor must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn entered(
        near: [__m256; 3],
        far: [__m256; 3],
        r: &RaySetup,
        t_max: f32,
    ) -> (__m256i, __m256) {
        let mut t_enter = _mm256_setzero_ps();
        let mut t_exit = _mm256_set1_ps(t_max);
        for a in 0..3 {
            // (plane − o)·(1/d): subtraction then product, both monotonic, so a box
            // thin as a wall keeps its entry before its exit.
            let (o, inv) = (r.origin[a], r.inv[a]);
            t_enter = _mm256_max_ps(t_enter, _mm256_mul_ps(_mm256_sub_ps(near[a], o), inv));
            let exit = _mm256_mul_ps(_mm256_sub_ps(far[a], o), r.inv_exit[a]);
            t_exit = _mm256_min_ps(t_exit, exit);
        }
        (
            _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_exit)),
            t_enter,
        )
    }

    /// The bits each child of a compressed node sets in its hit mask (obvhs's encoding:
    /// internal children in the top byte, leaf primitives in the low 24 bits), decoded from
    /// its meta bytes as obvhs's `get_child_and_index_bits` does, one child per lane: a
    /// child's meta byte holds its unary primitive count (or 1 for an internal child) in bits
    /// 5–7 and the bit it lands on in bits 0–4; an internal child's bit (24 + slot) is
    /// permuted by the ray's octant so the nearest child ends up highest. (A decoded node
    /// keeps these worked out: [`WideNode::hit_bits`].)
    ///
    /// # Safety
    /// The processor must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn meta_bits(node: &CwBvhNode, oct_inv4: u32) -> __m256i {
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
        _mm256_sllv_epi32(child_bits, bit_index)
    }

    /// The OR of eight lanes: a node's hit mask from its entered children's bits.
    ///
    /// # Safety
    /// The processor must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn or_lanes(bits: __m256i) -> u32 {
        let x = _mm_or_si128(
            _mm256_castsi256_si128(bits),
            _mm256_extracti128_si256::<1>(bits),
        );
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b0100_1110>(x));
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b1011_0001>(x));
        _mm_cvtsi128_si32(x) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each node's depth below the root, by walking the tree from the root.
    fn depths(nodes: &[CwBvhNode]) -> Vec<Option<u32>> {
        let mut depth = vec![None; nodes.len()];
        let mut stack = vec![(0u32, 0u32)];
        while let Some((index, d)) = stack.pop() {
            assert!(
                depth[index as usize].is_none(),
                "node {index} reached twice"
            );
            depth[index as usize] = Some(d);
            let n = &nodes[index as usize];
            for child in internal_children(n) {
                stack.push((child, d + 1));
            }
        }
        depth
    }

    /// The renumbered tree has every node once, reachable from the root, with the same
    /// children's boxes; its first `top` nodes are the shallowest, in breadth-first order.
    #[test]
    fn top_levels_come_first_and_the_tree_is_unchanged() {
        let tree = crate::bench::height_field(40).accel;
        let nodes = &tree.nodes;
        let old_depths = depths(nodes);
        assert!(old_depths.iter().all(Option::is_some));
        for top in [1, 9, nodes.len() / 4, nodes.len()] {
            let renumbered = top_levels_first(nodes, top);
            assert_eq!(renumbered.len(), nodes.len());
            let new_depths: Vec<u32> = depths(&renumbered)
                .into_iter()
                .map(|d| d.unwrap())
                .collect();
            let placed = top.min(nodes.len());
            assert!(
                new_depths[..placed].windows(2).all(|w| w[0] <= w[1]),
                "top {top}"
            );
            let deepest_top = new_depths[..placed].iter().max().unwrap();
            assert!(
                new_depths[placed..].iter().all(|d| d >= deepest_top),
                "top {top}"
            );
            // The same multiset of nodes at each depth, boxes and leaves included.
            let key = |n: &CwBvhNode, d: u32| {
                (
                    d,
                    n.p.to_array().map(f32::to_bits),
                    n.child_min_x,
                    n.child_max_z,
                    n.child_meta,
                    n.primitive_base_idx,
                )
            };
            let mut before: Vec<_> = nodes
                .iter()
                .zip(&old_depths)
                .map(|(n, d)| key(n, d.unwrap()))
                .collect();
            let mut after: Vec<_> = renumbered
                .iter()
                .zip(&new_depths)
                .map(|(n, &d)| key(n, d))
                .collect();
            before.sort_unstable();
            after.sort_unstable();
            assert_eq!(before, after, "top {top}");
        }
    }

    /// A decoded node's [`WideNode::hit_bits`], selected by a ray's [`hit_bits_selection`], are the
    /// bits obvhs's `get_child_and_index_bits` gives each child, for every node and octant,
    /// leaves and internal children alike (the test counts both, so it cannot pass vacuously).
    #[test]
    fn decoded_hit_bits_are_obvhs_child_bits() {
        let tree = crate::bench::height_field(40).accel;
        let (mut leaves, mut inner) = (0, 0);
        for node in &tree.nodes {
            let w = WideNode::decode(node);
            for octant in 0..8u32 {
                let oct_inv4 = octant * 0x0101_0101;
                let selection = hit_bits_selection(oct_inv4);
                let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
                for (c, (bits, selected)) in w.hit_bits.iter().zip(selection).enumerate() {
                    let expected = extract_byte64(child_bits8, c) << extract_byte64(bit_index8, c);
                    assert_eq!(bits & selected, expected, "{node:?} child {c}");
                    if octant == 0 && expected != 0 {
                        if expected >= 1 << 24 {
                            inner += 1;
                        } else {
                            leaves += 1;
                        }
                    }
                }
            }
        }
        assert!(
            leaves > 100 && inner > 100,
            "{leaves} leaves, {inner} internal children"
        );
    }
}

//! The CWBVH traversal loop of Ylitie, Karras and Laine, "Efficient Incoherent Ray Traversal
//! on GPUs Through Compressed Wide BVHs" (HPG 2017), Algorithm 1, as obvhs's `traverse!`
//! macro runs it on a CPU, with two changes: a node's leaf primitives are handed to the caller
//! all at once, as the 24-bit mask of the node's hit mask, so they can be tested eight at a
//! time (see `triangles.rs`) rather than one per loop iteration; and closest-hit queries test
//! a node's leaves after its internal children (see [`traverse`]).
//!
//! A *group* is (base index, bits): a node group holds the child base index and, in bits
//! 24–31, the children still to visit (in the order the node test's octant-dependent bit
//! placement gives: nearest first), with the node's internal-child mask in bits 0–7 to find a
//! child's index among its siblings. A deferred leaf's entry (closest-hit queries, see
//! [`traverse`]) holds the node's index and its 24-bit primitive mask, top byte clear.

use obvhs::cwbvh::node::CwBvhNode;

/// Stack entries: two per tree level at most, a node group and a deferred leaf. obvhs keeps
/// CWBVHs shallower than 32 levels (`CwBvh::validate`); past this depth the last entry would
/// be overwritten (nodes skipped, never memory touched out of bounds).
const STACK: usize = 64;

/// The octant of `dir` in the form the node tests expect (obvhs's `oct_inv4`): for each axis
/// with a non-negative direction, its bit set in every byte.
#[inline(always)]
pub fn octant_inv4(dir: glam::Vec3) -> u32 {
    (if dir.x < 0.0 { 0 } else { 0x0404_0404 })
        | (if dir.y < 0.0 { 0 } else { 0x0202_0202 })
        | (if dir.z < 0.0 { 0 } else { 0x0101_0101 })
}

/// What a node test knows of how far along the ray its entered leaf children begin, asked
/// only where the traversal puts those leaves off.
pub trait LeafEntry {
    /// The smallest entry distance of the node's entered leaf-child boxes (no greater than
    /// any of them).
    fn nearest(&self) -> f32;
}

impl LeafEntry for f32 {
    #[inline(always)]
    fn nearest(&self) -> f32 {
        *self
    }
}

/// Walks `nodes` front to back. `node_test(index, node, t_max)` returns the node's CWBVH hit
/// mask for boxes entered before `t_max`, with its leaves' [`LeafEntry`];
/// `leaf_test(index, node, mask, t_max)` tests the node's leaf primitives selected by the
/// 24-bit `mask`, may shorten `t_max`, and returns true to end the walk (an any-hit query
/// that found a blocker).
///
/// With `defer_leaves` (closest-hit queries), a node that has entered internal children as
/// well as leaves has its leaves tested after those children's subtrees, and only if the
/// nearest leaf box still begins before `t_max` by then. Ylitie et al. test a node's leaves at
/// once, whatever their distance: on `lamp-caustic` a camera ray that meets the glass sphere
/// first tested the table, floor and wall behind it, which sit in leaves near the root.
/// Embree orders leaves with the other children by distance; putting them off behind the
/// internal children is most of that at the cost of one stack entry (its camera rays: 2.70
/// block tests a ray fall to 1.72, node visits the same, the same hits).
#[inline(always)]
pub fn traverse<E: LeafEntry>(
    nodes: &[CwBvhNode],
    oct_inv4: u32,
    t_max: &mut f32,
    defer_leaves: bool,
    mut node_test: impl FnMut(usize, &CwBvhNode, f32) -> (u32, E),
    mut leaf_test: impl FnMut(usize, &CwBvhNode, u32, &mut f32) -> bool,
) {
    if nodes.is_empty() {
        return;
    }
    // Uninitialised: an entry is read only after it was written (`depth` counts them), and
    // zeroing 512 bytes per query was a tenth of a cornell-box query's instructions.
    let mut stack = [std::mem::MaybeUninit::<(u32, u32)>::uninit(); STACK];
    // A deferred leaf's entry distance, beside its stack entry (index, primitive mask), which
    // a node group's non-empty top byte tells apart.
    let mut leaf_entry = [std::mem::MaybeUninit::<f32>::uninit(); STACK];
    let mut depth = 0usize;
    // The root, as the only child of a virtual node.
    let mut group = (0u32, 0x8000_0000u32);
    loop {
        // The node whose leaf primitives are tested next, and which of them: a node just
        // visited, or a deferred leaf popped. One call site, so that the block test stays
        // inlined in the caller's AVX2 copy (a second one left the closure out of line, and
        // its intrinsics became calls: 5× slower).
        let (index, primitives) = if group.1 & 0xff00_0000 != 0 {
            let hits = group.1;
            let bit = 31 - hits.leading_zeros();
            group.1 &= !(1 << bit);
            if group.1 & 0xff00_0000 != 0 {
                stack[depth].write(group);
                depth = (depth + 1).min(STACK - 1);
            }
            // The child's slot, then its rank among the internal children below that slot.
            let slot = (bit - 24) ^ (oct_inv4 & 0xff);
            let rank = (hits & !(u32::MAX << slot)).count_ones();
            let index = (group.0 + rank) as usize;
            let node = &nodes[index];
            let (mask, leaves) = node_test(index, node, *t_max);
            group = (
                node.child_base_idx,
                (mask & 0xff00_0000) | node.imask as u32,
            );
            let primitives = mask & 0x00ff_ffff;
            if primitives == 0 {
                continue;
            }
            if defer_leaves && mask & 0xff00_0000 != 0 {
                stack[depth].write((index as u32, primitives));
                leaf_entry[depth].write(leaves.nearest());
                depth = (depth + 1).min(STACK - 1);
                continue;
            }
            (index, primitives)
        } else if depth > 0 {
            depth -= 1;
            // SAFETY: entries below `depth` were written by the pushes above, a leaf's
            // distance with its entry.
            group = unsafe { stack[depth].assume_init() };
            if !(defer_leaves && group.1 & 0xff00_0000 == 0) {
                continue;
            }
            // SAFETY: as above.
            if unsafe { leaf_entry[depth].assume_init() } > *t_max {
                continue;
            }
            (group.0 as usize, group.1)
        } else {
            return;
        };
        if leaf_test(index, &nodes[index], primitives, t_max) {
            return;
        }
    }
}

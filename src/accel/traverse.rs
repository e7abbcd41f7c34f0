//! The CWBVH traversal loop of Ylitie, Karras and Laine, "Efficient Incoherent Ray Traversal
//! on GPUs Through Compressed Wide BVHs" (HPG 2017), Algorithm 1, as obvhs's `traverse!`
//! macro runs it on a CPU, with one change: a node's leaf primitives are handed to the caller
//! all at once, as the 24-bit mask of the node's hit mask, so they can be tested eight at a
//! time (see `triangles.rs`) rather than one per loop iteration.
//!
//! A *group* is (base index, bits): a node group holds the child base index and, in bits
//! 24–31, the children still to visit (in the order the node test's octant-dependent bit
//! placement gives: nearest first), with the node's internal-child mask in bits 0–7 to find a
//! child's index among its siblings.

use obvhs::cwbvh::node::CwBvhNode;

/// Stack entries: one per tree level at most. obvhs keeps CWBVHs shallower than 32 levels
/// (`CwBvh::validate`); past this depth the last entry would be overwritten (nodes skipped,
/// never memory touched out of bounds).
const STACK: usize = 64;

/// The octant of `dir` in the form the node tests expect (obvhs's `oct_inv4`): for each axis
/// with a non-negative direction, its bit set in every byte.
#[inline(always)]
pub fn octant_inv4(dir: glam::Vec3) -> u32 {
    (if dir.x < 0.0 { 0 } else { 0x0404_0404 })
        | (if dir.y < 0.0 { 0 } else { 0x0202_0202 })
        | (if dir.z < 0.0 { 0 } else { 0x0101_0101 })
}

/// Walks `nodes` front to back. `node_test(index, node, t_max)` returns the node's CWBVH hit
/// mask for boxes entered before `t_max`; `leaf_test(index, node, mask, t_max)` tests the
/// node's leaf primitives selected by the 24-bit `mask`, may shorten `t_max`, and returns true
/// to end the walk (an any-hit query that found a blocker).
#[inline(always)]
pub fn traverse(
    nodes: &[CwBvhNode],
    oct_inv4: u32,
    t_max: &mut f32,
    mut node_test: impl FnMut(usize, &CwBvhNode, f32) -> u32,
    mut leaf_test: impl FnMut(usize, &CwBvhNode, u32, &mut f32) -> bool,
) {
    if nodes.is_empty() {
        return;
    }
    // Uninitialised: an entry is read only after it was written (`depth` counts them), and
    // zeroing 512 bytes per query was a tenth of a cornell-box query's instructions.
    let mut stack = [std::mem::MaybeUninit::<(u32, u32)>::uninit(); STACK];
    let mut depth = 0usize;
    // The root, as the only child of a virtual node.
    let mut group = (0u32, 0x8000_0000u32);
    loop {
        if group.1 & 0xff00_0000 != 0 {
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
            let mask = node_test(index, node, *t_max);
            group = (
                node.child_base_idx,
                (mask & 0xff00_0000) | node.imask as u32,
            );
            let primitives = mask & 0x00ff_ffff;
            if primitives != 0 && leaf_test(index, node, primitives, t_max) {
                return;
            }
        } else if depth > 0 {
            depth -= 1;
            // SAFETY: entries below `depth` were written by the push above.
            group = unsafe { stack[depth].assume_init() };
        } else {
            return;
        }
    }
}

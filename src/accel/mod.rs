//! Closest-hit and shadow (any-hit) queries over an obvhs compressed wide BVH (CWBVH,
//! Ylitie et al. 2017), built in parallel with PLOC.
//!
//! obvhs builds the tree; the traversal (`traverse.rs`) is that paper's loop with the leaf
//! primitives of a node tested eight at a time (`triangles.rs`) and conservative box tests
//! (`wide_node.rs`), whose child boxes are decoded to floats once for as many nodes as stay
//! in cache: the whole tree of a small scene, the top levels of a large one. Box and triangle
//! tests are both watertight: a ray aimed at a shared edge or vertex of a closed mesh never
//! passes through (`watertight_tests.rs`).
//!
//! Robustness without light leaks or acne: rays leave a surface from a point pushed off along
//! the geometric normal by a few ulps of its magnitude ([`offset_origin`]), and every query skips
//! the triangle it starts on (a flat triangle can never be hit again by a ray leaving it); shadow
//! rays also skip the triangle they end on, so no end-point offset is needed.

mod traverse;
mod triangles;
mod wide_node;

use crate::scene::Triangle;
use glam::Vec3;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::cwbvh::CwBvh;
use obvhs::BvhBuildParams;
use std::time::Duration;
use traverse::{octant_inv4, traverse};
use triangles::{TriangleBlock, LANES};
use wide_node::WideNode;

/// The largest decoded-node array worth keeping (see `Accel::build`): a few MiB, about what
/// stays in this machine's caches.
const WIDE_NODES_MAX_BYTES: usize = 4 << 20;

/// How many nodes [`WIDE_NODES_MAX_BYTES`] holds decoded.
const WIDE_NODES_MAX: usize = WIDE_NODES_MAX_BYTES / std::mem::size_of::<WideNode>();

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
    nodes: Vec<CwBvhNode>,
    /// The eight child boxes of the first nodes (all of them in a small tree, the top levels
    /// of a large one) decoded to f32 (conservatively rounded), with each child's hit-mask
    /// bits, for the AVX2 node test: the same tree and traversal order, without unpacking
    /// bytes per visit.
    wide: Vec<WideNode>,
    /// Each node's leaf primitives, eight to a block: the primitive at offset k of node n
    /// (bit k of its hit mask) is lane k % 8 of block `first_block[n] + k / 8`.
    blocks: Vec<TriangleBlock>,
    first_block: Vec<u32>,
    triangles: usize,
}

impl Accel {
    /// Builds over every triangle with a non-zero, finite area (degenerate ones cannot be hit),
    /// each exact copy of a triangle (the same vertices and material, as a mesh instanced
    /// twice at one place gives) counted once: the first. Copies are hit at the same distance
    /// anyway, the tie going to whichever the traversal meets first; and obvhs's build is
    /// quadratic in coincident triangles (4 000 instances of a ten-triangle mesh in one place,
    /// a 150 KB file, took 3.3 s to open), which a hostile file must not be able to ask for.
    pub fn build(triangles: &[Triangle]) -> Self {
        Self::build_decoding(triangles, WIDE_NODES_MAX)
    }

    /// [`Accel::build`] keeping at most `decoded` nodes' boxes decoded (tests use small
    /// limits to reach the partly decoded trees of large scenes).
    fn build_decoding(triangles: &[Triangle], decoded: usize) -> Self {
        let mut ids: Vec<u32> = Vec::with_capacity(triangles.len());
        let mut build_tris = Vec::with_capacity(triangles.len());
        let mut seen = std::collections::HashSet::with_capacity(triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            let a = t.area();
            let key = (t.p.map(|p| p.to_array().map(f32::to_bits)), t.material);
            if a > 0.0 && a.is_finite() && t.p.iter().all(|p| p.is_finite()) && seen.insert(key) {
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
                nodes: Vec::new(),
                wide: Vec::new(),
                blocks: Vec::new(),
                first_block: Vec::new(),
                triangles: 0,
            };
        }
        let mut bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &build_tris,
            build_params(build_tris.len()),
            &mut Duration::default(),
        );
        // Decoded nodes are 224 bytes against the compressed 80: faster while they stay in
        // cache (cornell-box: +7% samples/s), slower once they do not (a million triangles,
        // every node decoded: −12% rays/s on the Xeon; both measured with 192-byte nodes).
        // So a large tree keeps only its top levels decoded, the nodes every ray visits,
        // renumbered to come first; its lower levels are tested compressed.
        if bvh.nodes.len() > decoded {
            bvh.nodes = wide_node::top_levels_first(&bvh.nodes, decoded);
        }
        let (blocks, first_block) = leaf_blocks(&bvh, |i| {
            let t = &build_tris[i as usize];
            ([t.v0.into(), t.v1.into(), t.v2.into()], ids[i as usize])
        });
        let wide = bvh
            .nodes
            .iter()
            .take(decoded)
            .map(WideNode::decode)
            .collect();
        Accel {
            nodes: bvh.nodes,
            wide,
            blocks,
            first_block,
            triangles: build_tris.len(),
        }
    }

    /// Triangles in the tree (the scene's, less the degenerate ones and exact copies).
    pub fn triangle_count(&self) -> usize {
        self.triangles
    }

    /// Bytes of the tree: compressed nodes, decoded nodes (a large tree's top levels) and triangle
    /// blocks, whose lanes a node's leaves leave unused are counted too.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        self.nodes.len() * size_of::<CwBvhNode>()
            + self.wide.len() * size_of::<WideNode>()
            + self.blocks.len() * size_of::<TriangleBlock>()
            + self.first_block.len() * size_of::<u32>()
    }

    /// Triangle lanes laid out in blocks (a triangle split across leaves counts once per
    /// leaf), and the blocks' lanes in all: their ratio is the blocks' fill.
    pub fn block_lanes(&self) -> (usize, usize) {
        let used = self
            .blocks
            .iter()
            .flat_map(|b| b.id)
            .filter(|&id| id != NO_TRIANGLE);
        (used.count(), self.blocks.len() * LANES)
    }

    /// The closest hit along `origin + t·dir`, t in (0, t_max), ignoring triangle `skip`.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32, skip: u32) -> Option<Hit> {
        self.query::<false>(origin, dir, t_max, [skip, NO_TRIANGLE], &every_hit)
    }

    /// [`Accel::intersect`] calling `candidate(triangle)` on each nearer hit as the traversal
    /// finds it, the last call being the hit it returns: time for a caller to bring what it
    /// will read of that triangle into the cache while the traversal goes on.
    #[inline]
    pub fn intersect_hinting(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: u32,
        candidate: &impl Fn(u32),
    ) -> Option<Hit> {
        let meets = |triangle, _, _| {
            candidate(triangle);
            true
        };
        self.query::<false>(origin, dir, t_max, [skip, NO_TRIANGLE], &meets)
    }

    /// True when something blocks `origin + t·dir` for t in (0, t_max), ignoring the triangles
    /// the segment starts and ends on.
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32, skip_a: u32, skip_b: u32) -> bool {
        self.query::<true>(origin, dir, t_max, [skip_a, skip_b], &every_hit)
            .is_some()
    }

    /// [`Accel::intersect`] counting only the hits that `meets(triangle, b1, b2)` accepts: the
    /// others are holes the ray passes through (alpha-masked materials).
    #[inline]
    pub fn intersect_where(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: u32,
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        self.query::<false>(origin, dir, t_max, [skip, NO_TRIANGLE], meets)
    }

    /// [`Accel::occluded`] counting only the blockers that `meets` accepts.
    #[inline]
    pub fn occluded_where(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: [u32; 2],
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> bool {
        self.query::<true>(origin, dir, t_max, skip, meets)
            .is_some()
    }

    /// The nearest hit (or with `ANY`, the first found) ignoring the triangles in `skip` and
    /// the hits `meets` rejects.
    #[inline(always)]
    fn query<const ANY: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: [u32; 2],
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        // −0.0 components become +0.0 (x + 0 is x for every other x): the box tests take a
        // component's sign from `< 0.0` for the near plane, so its reciprocal must be +MAX, not
        // −MAX; with −0.0 an axis-aligned ray such as a directional light's straight down,
        // (−0, −1, −0), had its near and far planes swapped and missed everything.
        let dir = dir + Vec3::ZERO;
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2_fma() {
            // SAFETY: the processor has AVX2 and FMA (checked just above).
            return unsafe { self.query_avx2::<ANY>(origin, dir, t_max, skip, meets) };
        }
        self.query_portable::<ANY>(origin, dir, t_max, skip, meets)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,popcnt,lzcnt,bmi1,bmi2")]
    fn query_avx2<const ANY: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: [u32; 2],
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        // SAFETY: this function runs only where the processor has AVX2 and FMA.
        let ray = triangles::ShearedRay::new(origin, dir);
        let blocks = unsafe { triangles::x86::Avx2Blocks::new(&ray, skip) };
        // SAFETY: as above.
        let nodes = unsafe { wide_node::Avx2Nodes::new(&self.wide, origin, dir) };
        let hit = self.query_with::<ANY>(dir, t_max, &nodes, &blocks, meets);
        if hit.is_some_and(|h| h.t == 0.0) {
            // A hit within the error bound on t, which the AVX2 block test reports at t = 0
            // and only the portable one settles (`TriangleBlock::clearly_in_front`): a few
            // rays in a million are asked again.
            return self.query_portable::<ANY>(origin, dir, t_max, skip, meets);
        }
        hit
    }

    /// The query with the portable node and triangle tests: the path for processors without
    /// AVX2, the baseline the fast path is tested against, and the second opinion for the
    /// few rays the fast path cannot decide. Out of line, so that it adds no code to the fast
    /// query (a call inlined into it cost 3–5% more instructions a query).
    #[inline(never)]
    fn query_portable<const ANY: bool>(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        skip: [u32; 2],
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        let dir = dir + Vec3::ZERO; // −0.0 to +0.0, as in `query`
        let blocks = PortableBlocks {
            ray: triangles::ShearedRay::new(origin, dir),
            skip,
        };
        let nodes = wide_node::PortableNodes::new(origin, dir);
        self.query_with::<ANY>(dir, t_max, &nodes, &blocks, meets)
    }

    /// The traversal with a node test and a triangle-block test. A block's nearest hit that
    /// `meets` rejects is taken out of the block's lanes and the block tested again, so the
    /// next nearest counts; with [`every_hit`] that loop folds away (one test per block).
    #[inline(always)]
    fn query_with<const ANY: bool>(
        &self,
        dir: Vec3,
        t_max: f32,
        nodes: &impl NodeTest,
        blocks: &impl BlockTest,
        meets: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        let oct = octant_inv4(dir);
        let mut t = t_max;
        let mut best: Option<Hit> = None;
        traverse(
            &self.nodes,
            oct,
            &mut t,
            !ANY,
            |index, node, t| nodes.hit_mask(index, node, t, oct),
            |index, _, mask, t| {
                for (block, mut lanes) in self.node_blocks(index, mask) {
                    while let Some(h) = blocks.nearest::<ANY>(block, lanes, *t) {
                        let triangle = block.id[h.lane];
                        if !meets(triangle, h.b1, h.b2) {
                            lanes &= !(1 << h.lane);
                            continue;
                        }
                        *t = h.t;
                        best = Some(Hit {
                            t: h.t,
                            triangle,
                            b1: h.b1,
                            b2: h.b2,
                        });
                        if ANY {
                            return true;
                        }
                        break;
                    }
                }
                false
            },
        );
        best
    }

    /// The blocks of node `index` that `mask` (its hit mask's 24 primitive bits) selects,
    /// each with its eight bits of that mask.
    #[inline(always)]
    fn node_blocks(
        &self,
        index: usize,
        mask: u32,
    ) -> impl Iterator<Item = (&TriangleBlock, u32)> + '_ {
        let first = self.first_block[index] as usize;
        (0..3).filter_map(move |k| {
            let lanes = (mask >> (k * LANES)) & 0xff;
            (lanes != 0).then(|| (&self.blocks[first + k], lanes))
        })
    }
}

/// The test that accepts every hit: the queries of scenes without alpha-tested materials.
#[inline(always)]
fn every_hit(_: u32, _: f32, _: f32) -> bool {
    true
}

/// A node test: the CWBVH hit mask of node `index` (obvhs's encoding: internal children in
/// the top byte, leaf primitives in the low 24 bits) for boxes entered before `t_max`, and
/// where its entered leaf boxes begin.
trait NodeTest {
    type Leaves: traverse::LeafEntry;
    fn hit_mask(
        &self,
        index: usize,
        node: &CwBvhNode,
        t_max: f32,
        oct_inv4: u32,
    ) -> (u32, Self::Leaves);
}

/// A triangle-block test: the nearest hit in (0, t_max) among a block's `lanes` (with `ANY`,
/// the lowest lane hit).
trait BlockTest {
    fn nearest<const ANY: bool>(
        &self,
        block: &TriangleBlock,
        lanes: u32,
        t_max: f32,
    ) -> Option<triangles::LaneHit>;
}

/// The portable block test, skipping the triangles in `skip`.
struct PortableBlocks {
    ray: triangles::ShearedRay,
    skip: [u32; 2],
}

impl BlockTest for PortableBlocks {
    #[inline(always)]
    fn nearest<const ANY: bool>(
        &self,
        block: &TriangleBlock,
        lanes: u32,
        t_max: f32,
    ) -> Option<triangles::LaneHit> {
        triangles::closest_in_block::<ANY>(block, lanes, &self.ray, t_max, self.skip)
    }
}

/// Lays each node's leaf primitives out in blocks of eight (see [`Accel::blocks`]).
/// `triangle(i)` gives build triangle i's vertices and scene index.
fn leaf_blocks(
    bvh: &CwBvh,
    triangle: impl Fn(u32) -> ([Vec3; 3], u32),
) -> (Vec<TriangleBlock>, Vec<u32>) {
    let mut blocks = Vec::new();
    let mut first_block = Vec::with_capacity(bvh.nodes.len());
    for node in &bvh.nodes {
        first_block.push(blocks.len() as u32);
        // A leaf child's meta byte is its unary primitive count (bits 5–7) over its offset
        // among the node's primitives (bits 0–4); internal children are flagged in `imask`.
        let count = (0..8)
            .filter(|&slot| node.imask & (1 << slot) == 0)
            .map(|slot| {
                let meta = node.child_meta[slot] as u32;
                (meta & 0x1f) + (meta >> 5).count_ones()
            })
            .filter(|&end| end > 0)
            .max()
            .unwrap_or(0) as usize;
        let start = blocks.len();
        blocks.resize(start + count.div_ceil(LANES), TriangleBlock::default());
        for k in 0..count {
            let i = bvh.primitive_indices[node.primitive_base_idx as usize + k];
            let (p, id) = triangle(i);
            blocks[start + k / LANES].set(k % LANES, p, id);
        }
    }
    (blocks, first_block)
}

/// obvhs's "slow" preset: spatial pre-splits of large triangles (the Cornell box's walls are
/// two triangles each) and a wider PLOC search. Measured against "medium": 7% fewer
/// instructions per sample on cornell-box, 20% more rays/s on a million-triangle height field,
/// for a 1.5× longer build (2.4 s instead of 1.6 s at a million triangles, scene set-up
/// included), which a progressive renderer recovers within its first seconds.
fn build_params(_triangles: usize) -> BvhBuildParams {
    BvhBuildParams::slow_build()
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

    /// The hinting query finds the same hits as the plain one, and the last candidate it
    /// hands on is the hit it returns (the one a caller prefetches for).
    #[test]
    fn hinting_queries_hand_on_their_hit_last() {
        let scene = crate::bench::height_field(40);
        let rays = crate::bench::random_rays(&scene, 4_000, 5);
        let mut hits = 0;
        for r in rays.iter().filter(|r| !r.shadow) {
            let last = std::cell::Cell::new(None);
            let candidates = std::cell::Cell::new(0);
            let hinted =
                scene
                    .accel
                    .intersect_hinting(r.origin, r.dir, r.t_max, NO_TRIANGLE, &|t| {
                        last.set(Some(t));
                        candidates.set(candidates.get() + 1);
                    });
            let plain = scene.accel.intersect(r.origin, r.dir, r.t_max, NO_TRIANGLE);
            assert_eq!(
                hinted.map(|h| (h.triangle, h.t, h.b1, h.b2)),
                plain.map(|h| (h.triangle, h.t, h.b1, h.b2))
            );
            assert_eq!(last.get(), plain.map(|h| h.triangle));
            assert_eq!(candidates.get() == 0, plain.is_none());
            hits += plain.is_some() as u32;
        }
        assert!(hits > 500, "{hits}");
    }

    /// The fast paths (AVX2 triangle blocks under decoded, compressed or partly decoded
    /// nodes, the last as a large scene's tree is) and the portable one (obvhs's
    /// compressed-node test, one lane at a time) find the same hits, to the bit, and the
    /// nearest one, as testing every triangle finds it.
    #[test]
    fn fast_portable_and_brute_force_queries_agree() {
        let scene = crate::bench::height_field(40);
        let mut compressed = Accel::build(&scene.triangles);
        compressed.wide.clear();
        assert_eq!(scene.accel.wide.len(), scene.accel.nodes.len());
        let partly = Accel::build_decoding(&scene.triangles, scene.accel.nodes.len() / 3);
        assert!(!partly.wide.is_empty() && partly.wide.len() < partly.nodes.len());
        let rays = crate::bench::random_rays(&scene, 10_000, 9);
        let brute_force = |o: Vec3, d: Vec3, t_max: f32| {
            let mut nearest = t_max;
            let ray = triangles::ShearedRay::new(o, d + Vec3::ZERO);
            for (i, t) in scene.triangles.iter().enumerate() {
                let mut block = TriangleBlock::default();
                block.set(0, t.p, i as u32);
                if let Some(h) =
                    triangles::closest_in_block::<false>(&block, 1, &ray, nearest, [NO_TRIANGLE; 2])
                {
                    nearest = h.t;
                }
            }
            (nearest < t_max).then_some(nearest)
        };
        let key = |h: Option<Hit>| h.map(|h| (h.triangle, h.t, h.b1, h.b2));
        for r in &rays {
            let whole = scene.accel.intersect(r.origin, r.dir, r.t_max, NO_TRIANGLE);
            let part = partly.intersect(r.origin, r.dir, r.t_max, NO_TRIANGLE);
            assert_eq!(key(whole), key(part));
        }
        for accel in [&scene.accel, &compressed, &partly] {
            let (mut hits, mut blocked) = (0, 0);
            for r in &rays {
                let (o, d) = (r.origin, r.dir);
                if r.shadow {
                    let a = accel.occluded(o, d, r.t_max, NO_TRIANGLE, NO_TRIANGLE);
                    let b = accel
                        .query_portable::<true>(o, d, r.t_max, [NO_TRIANGLE; 2], &every_hit)
                        .is_some();
                    assert_eq!(a, b);
                    assert_eq!(a, brute_force(o, d, r.t_max).is_some());
                    blocked += a as u32;
                } else {
                    let a = accel.intersect(o, d, r.t_max, NO_TRIANGLE);
                    let b =
                        accel.query_portable::<false>(o, d, r.t_max, [NO_TRIANGLE; 2], &every_hit);
                    assert_eq!(key(a), key(b));
                    assert_eq!(a.map(|h| h.t), brute_force(o, d, r.t_max));
                    hits += a.is_some() as u32;
                }
            }
            assert!(hits > 1000 && blocked > 1000, "{hits} {blocked}");
        }
    }

    /// A node's leaves put off behind its internal children (closest-hit queries) find the
    /// same hits as leaves tested at once, with fewer block tests: on `lamp-caustic`'s camera
    /// rays, which meet the sphere, the ring or the table before the floor and wall that sit
    /// in leaves near the root, about 0.64 as many (1.72 against 2.70 a ray over 128² camera
    /// rays, 8 passes).
    #[test]
    fn deferred_leaves_find_the_same_hits_with_fewer_block_tests() {
        let scene = std::sync::Arc::new(crate::scene::builtin::open("lamp-caustic").unwrap());
        let (rays, _) = crate::bench::integrator_rays(&scene, "mis", &[], 48, 1).unwrap();
        let camera_rays: Vec<_> = rays
            .iter()
            .filter(|r| !r.shadow && r.skip[0] == NO_TRIANGLE)
            .collect();
        assert_eq!(camera_rays.len(), 48 * 48);
        let accel = &scene.accel;
        let walk = |o: Vec3, d: Vec3, t_max: f32, defer: bool| {
            let d = d + Vec3::ZERO;
            let nodes = wide_node::PortableNodes::new(o, d);
            let blocks = PortableBlocks {
                ray: triangles::ShearedRay::new(o, d),
                skip: [NO_TRIANGLE; 2],
            };
            let oct = octant_inv4(d);
            let (mut t, mut hit, mut tests) = (t_max, None, 0);
            traverse(
                &accel.nodes,
                oct,
                &mut t,
                defer,
                |index, node, t| nodes.hit_mask(index, node, t, oct),
                |index, _, mask, t| {
                    for (block, lanes) in accel.node_blocks(index, mask) {
                        tests += 1;
                        if let Some(h) = blocks.nearest::<false>(block, lanes, *t) {
                            *t = h.t;
                            hit = Some((block.id[h.lane], h.t));
                        }
                    }
                    false
                },
            );
            (hit, tests)
        };
        let (mut at_once, mut deferred) = (0, 0);
        for r in &camera_rays {
            let (a, tests_a) = walk(r.origin, r.dir, r.t_max, false);
            let (b, tests_b) = walk(r.origin, r.dir, r.t_max, true);
            assert_eq!(a, b);
            let fast = accel.intersect(r.origin, r.dir, r.t_max, NO_TRIANGLE);
            assert_eq!(a, fast.map(|h| (h.triangle, h.t)));
            (at_once, deferred) = (at_once + tests_a, deferred + tests_b);
        }
        let ratio = deferred as f64 / at_once as f64;
        assert!(
            ratio < 0.75,
            "{deferred} block tests deferred, {at_once} at once"
        );
    }

    /// Axis-aligned rays hit whatever the sign of their zero components (a directional light
    /// straight down emits along (−0, −1, −0)): every combination of ±0.
    #[test]
    fn axis_aligned_rays_with_negative_zeros_hit() {
        let floor = vec![
            tri([
                Vec3::new(-1.0, 0.0, -1.0),
                Vec3::new(-1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
            ]),
            tri([
                Vec3::new(-1.0, 0.0, -1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, -1.0),
            ]),
        ];
        let accel = Accel::build(&floor);
        let o = Vec3::new(-0.4, 1.4, -0.4);
        for (x, z) in [(0.0f32, 0.0f32), (-0.0, -0.0), (0.0, -0.0), (-0.0, 0.0)] {
            let d = Vec3::new(x, -1.0, z);
            let h = accel.intersect(o, d, f32::INFINITY, NO_TRIANGLE);
            assert!(h.is_some_and(|h| (h.t - 1.4).abs() < 1e-5), "{d:?}");
            assert!(
                accel.occluded(o, d, 10.0, NO_TRIANGLE, NO_TRIANGLE),
                "{d:?}"
            );
            assert!(
                accel
                    .query_portable::<false>(o, d, f32::INFINITY, [NO_TRIANGLE; 2], &every_hit)
                    .is_some(),
                "{d:?}"
            );
        }
    }

    /// A ray leaving a wall just above a large floor, heading into it, hits the floor: the
    /// error bound on t (about 1e-5 for these 6-unit triangles) rejected such hits and the rays
    /// went through (a leak at concave corners, found against Embree); the exact plane test
    /// takes them. Rays that start on the floor's plane, or leave it, still never meet it or
    /// its coplanar neighbour.
    #[test]
    fn rays_leaving_a_wall_next_to_the_floor_hit_the_floor() {
        let floor = |a: [f32; 2], b: [f32; 2], c: [f32; 2]| {
            tri([a, b, c].map(|[x, z]| Vec3::new(x, 0.0, z)))
        };
        let tris = vec![
            floor([-3.0, -3.0], [-3.0, 3.0], [3.0, 3.0]),
            floor([-3.0, -3.0], [3.0, 3.0], [3.0, -3.0]),
            // the back wall, z = −1.5, facing +z
            tri([
                Vec3::new(-3.0, 0.0, -1.5),
                Vec3::new(3.0, 0.0, -1.5),
                Vec3::new(3.0, 3.0, -1.5),
            ]),
            tri([
                Vec3::new(-3.0, 0.0, -1.5),
                Vec3::new(3.0, 3.0, -1.5),
                Vec3::new(-3.0, 3.0, -1.5),
            ]),
        ];
        let accel = Accel::build(&tris);
        let queries = |o: Vec3, d: Vec3, skip: u32| {
            let fast = accel.intersect(o, d, f32::INFINITY, skip);
            let portable =
                accel.query_portable::<false>(o, d, f32::INFINITY, [skip; 2], &every_hit);
            let key = |h: Option<Hit>| h.map(|h| (h.triangle, h.t, h.b1, h.b2));
            assert_eq!(key(fast), key(portable), "{o:?} {d:?}");
            fast
        };
        // The ray of `glass-ball` that went through its floor (README, "Traversal against
        // Embree"): 1.4e-5 above the floor, Embree's hit at t = 2.7574e-5.
        let o = Vec3::new(1.289_289_1, 0.000_013_890_247, -1.499_998_5);
        let d = Vec3::new(0.173_696_76, -0.504_387_6, 0.845_826_57);
        let h = queries(o, d, 2).expect("the corner ray hits the floor");
        assert!(h.triangle < 2 && (h.t - 2.7574e-5).abs() < 1e-8, "{h:?}");
        let mut rng = crate::sampler::Pcg32::new(7, 3);
        for i in 0..400 {
            // Points on the wall 3e-6 to 3e-4 above the floor, pushed off it as the
            // integrators do, and directions into the floor at every steepness.
            let height = 3e-6 * 100f32.powf(i as f32 / 400.0);
            let p = Vec3::new(rng.next_f32() * 5.0 - 2.5, height, -1.5);
            let down = 0.02 + 0.98 * rng.next_f32();
            let d = Vec3::new(rng.next_f32() - 0.5, -down, 1.0).normalize();
            let o = offset_origin(p, Vec3::Z, d);
            let h = queries(o, d, 2).unwrap_or_else(|| panic!("{o:?} {d:?} leaked"));
            assert!(h.triangle < 2, "{o:?} {d:?} {h:?}");
            assert!((o.y + h.t * d.y).abs() < 1e-6, "{o:?} {d:?} {h:?}");
            // Leaving the floor upwards, near the edge the two floor triangles share, even
            // at a grazing angle: never the floor again.
            let q = Vec3::new(p.x, 0.0, p.x + 1e-4 * (rng.next_f32() - 0.5));
            let up = Vec3::new(rng.next_f32() - 0.5, height, rng.next_f32() - 0.5).normalize();
            let start = offset_origin(q, Vec3::Y, up);
            let skip = if q.z > q.x { 0 } else { 1 };
            if let Some(h) = queries(start, up, skip) {
                assert!(h.triangle >= 2, "{start:?} {up:?} {h:?}");
            }
            // Starting on the floor's plane itself (a camera placed in the floor): no hit
            // on it whichever way the ray goes.
            let on_plane = Vec3::new(p.x, 0.0, rng.next_f32() * 2.0 - 0.5);
            for dir in [d, Vec3::new(d.x, -d.y, d.z)] {
                if let Some(h) = queries(on_plane, dir, NO_TRIANGLE) {
                    assert!(h.triangle >= 2, "{on_plane:?} {dir:?} {h:?}");
                }
            }
        }
    }

    /// Exact copies (a mesh instanced many times at one place) are built once; a copy with
    /// another material, or moved by an ulp, is kept.
    #[test]
    fn exact_copies_are_built_once() {
        let t = tri([Vec3::ZERO, Vec3::X, Vec3::Y]);
        let mut other_material = t;
        other_material.material = 1;
        let mut moved = t;
        moved.p[2].y = 1.0f32.next_up();
        let mut tris = vec![t; 4000];
        tris.extend([other_material, moved]);
        let accel = Accel::build(&tris);
        assert_eq!(accel.triangle_count(), 3);
        let h = accel
            .intersect(
                Vec3::new(0.2, 0.2, 1.0),
                -Vec3::Z,
                f32::INFINITY,
                NO_TRIANGLE,
            )
            .unwrap();
        assert!(h.triangle == 0 || h.triangle >= 4000, "{}", h.triangle);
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

#[cfg(test)]
mod watertight_tests;

//! A spatial hash grid over points for fixed-radius range queries: the merge primitive's
//! lookup (SmallVCM's `HashGrid`, after Teschner et al., "Optimized Spatial Hashing for
//! Collision Detection of Deformable Objects", 2003). Cells are 2r wide, so the points within r
//! of a query lie in the 2×2×2 cells nearest to it; cells are hashed into as many buckets as
//! there are points, and the points are sorted by bucket (a counting sort), so a build is two
//! passes over the points and a query reads at most eight contiguous runs.
//!
//! Two of those eight cells may share a bucket; each bucket is read once per query, so no
//! point is ever counted twice (SmallVCM reads a shared bucket twice).

use crate::memory;
use glam::{IVec3, Vec3};

pub struct HashGrid {
    radius: f32,
    inv_cell: f32,
    min: Vec3,
    /// Point indices, sorted by bucket.
    indices: Vec<u32>,
    /// Bucket b's points are `indices[starts[b]..starts[b + 1]]`.
    starts: Vec<u32>,
    /// The points' positions in the order of `indices`.
    positions: Vec<Vec3>,
}

impl HashGrid {
    /// Builds the grid over `positions` for queries of radius `radius` (> 0).
    pub fn build(positions: Vec<Vec3>, radius: f32) -> Self {
        let radius = radius.max(1e-30);
        let inv_cell = 0.5 / radius;
        // The corner of the finite points only. A −∞ coordinate would put every other point's
        // cell at +∞, all in one bucket that each query reads whole; a NaN (`Vec3::min` keeps
        // the second operand when the comparison fails) would reset the corner to the next
        // point, leaving earlier points below it with negative cells, where the truncation
        // below is not the query's floor and their merges go missing.
        let min = positions
            .iter()
            .filter(|p| p.is_finite())
            .fold(Vec3::splat(f32::INFINITY), |m, p| m.min(*p));
        let buckets = positions.len().max(1);
        // Every array comes from the last pass's grid where there was one (`memory::reuse`):
        // megabytes a pass, which as new allocations are fresh pages to fault in and zero.
        let mut grid = HashGrid {
            radius,
            inv_cell,
            min,
            indices: memory::reuse(),
            starts: memory::reuse(),
            positions,
        };
        grid.indices.resize(grid.positions.len(), 0);
        grid.starts.resize(buckets + 1, 0);
        let mut bucket_of: Vec<u32> = memory::reuse();
        bucket_of.extend(
            grid.positions
                .iter()
                .map(|p| grid.bucket(grid.cell(*p)) as u32),
        );
        for &b in &bucket_of {
            grid.starts[b as usize + 1] += 1;
        }
        for b in 0..buckets {
            grid.starts[b + 1] += grid.starts[b];
        }
        let mut next: Vec<u32> = memory::reuse();
        next.extend_from_slice(&grid.starts);
        for (i, &b) in bucket_of.iter().enumerate() {
            grid.indices[next[b as usize] as usize] = i as u32;
            next[b as usize] += 1;
        }
        // The positions in bucket order, so that a query's distance tests read a bucket's
        // points as one contiguous run instead of one cache miss each through `indices`
        // (the loads were most of a query's time in `perf`).
        let mut sorted: Vec<Vec3> = memory::reuse();
        sorted.extend(grid.indices.iter().map(|&i| grid.positions[i as usize]));
        memory::keep(std::mem::replace(&mut grid.positions, sorted));
        memory::keep(bucket_of);
        memory::keep(next);
        grid
    }

    pub fn radius(&self) -> f32 {
        self.radius
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Heap bytes held (the positions and the two index arrays).
    pub fn memory_bytes(&self) -> usize {
        self.positions.len() * 12 + self.indices.len() * 4 + self.starts.len() * 4
    }

    #[inline]
    fn cell(&self, p: Vec3) -> Vec3 {
        (p - self.min) * self.inv_cell
    }

    /// The bucket of a stored point's cell. Its cell coordinates are ≥ 0 (`min` is the
    /// points' corner), so truncation is the floor: `floor` in the build, which runs in the
    /// baseline build, was a call to libm's `floorf` per point. Coordinates beyond i32's
    /// range saturate (such points share a cell, and the distance test tells them apart), and
    /// a non-finite point's never matter: no query is within the radius of it. Limit: cell
    /// coordinates above about 2²⁴ are computed in f32 with a spacing over one cell, so at
    /// a radius below about 3e-8 of the points' extent two points within r can land two cells
    /// apart and a merge is missed. Scene-derived radii (0.003 of the scene's radius, shrinking
    /// as i^−0.125) are far above that; a fix would compute cells in f64.
    #[inline]
    fn bucket(&self, cell: Vec3) -> usize {
        self.bucket_of(cell.as_ivec3())
    }

    #[inline]
    fn bucket_of(&self, c: IVec3) -> usize {
        let h = (c.x as u32).wrapping_mul(73_856_093)
            ^ (c.y as u32).wrapping_mul(19_349_663)
            ^ (c.z as u32).wrapping_mul(83_492_791);
        // h · buckets / 2³² (Lemire, "Fast Random Integer Generation in an Interval", 2019):
        // the modulo it replaces was an integer division, eight a query.
        ((h as u64 * (self.starts.len() - 1) as u64) >> 32) as usize
    }

    /// Calls `visit(i)` for every point `i` within the radius of `p` (each once). Inlined
    /// always, so that it is compiled into the callers' AVX2 walks (`crate::simd`).
    #[inline(always)]
    pub fn query(&self, p: Vec3, mut visit: impl FnMut(usize)) {
        if self.positions.is_empty() || !p.is_finite() {
            return;
        }
        let c = self.cell(p);
        let base = c.floor();
        // The nearer neighbour cell along each axis: the ball of radius r (half a cell)
        // around p lies within these two.
        let frac = c - base;
        let step = IVec3::new(
            if frac.x < 0.5 { -1 } else { 1 },
            if frac.y < 0.5 { -1 } else { 1 },
            if frac.z < 0.5 { -1 } else { 1 },
        );
        let b0 = base.as_ivec3();
        let mut buckets = [0usize; 8];
        for (k, bucket) in buckets.iter_mut().enumerate() {
            let offset = IVec3::new(
                step.x * (k & 1) as i32,
                step.y * ((k >> 1) & 1) as i32,
                step.z * ((k >> 2) & 1) as i32,
            );
            // Wrapping: only a query more than 2³¹ cells below the corner has `b0` at
            // i32::MIN (a saturated cell's fraction is 0, so its step is −1), and no stored
            // point is within r of it; without the wrap, `cargo test`'s overflow checks panic.
            *bucket = self.bucket_of(b0.wrapping_add(offset));
        }
        buckets.sort_unstable();
        let r2 = self.radius * self.radius;
        for (k, &b) in buckets.iter().enumerate() {
            if k > 0 && buckets[k - 1] == b {
                continue;
            }
            let run = self.starts[b] as usize..self.starts[b + 1] as usize;
            for (&i, q) in self.indices[run.clone()].iter().zip(&self.positions[run]) {
                if (*q - p).length_squared() <= r2 {
                    visit(i as usize);
                }
            }
        }
    }
}

/// A grid's arrays are kept for the next pass's build (`memory::keep`).
impl Drop for HashGrid {
    fn drop(&mut self) {
        memory::keep(std::mem::take(&mut self.positions));
        memory::keep(std::mem::take(&mut self.indices));
        memory::keep(std::mem::take(&mut self.starts));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Pcg32;

    /// Every query finds exactly the points a brute-force search finds, each once, at radii
    /// from far below the point spacing to far above the cloud's size.
    #[test]
    fn queries_find_exactly_the_points_within_the_radius() {
        let mut rng = Pcg32::new(1, 2);
        let mut r3 = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let points: Vec<Vec3> = (0..5000).map(|_| r3() * 2.0 - 1.0).collect();
        for radius in [1e-6, 0.01, 0.1, 0.5, 10.0] {
            let grid = HashGrid::build(points.clone(), radius);
            for q in 0..200 {
                let p = if q % 4 == 0 {
                    points[q * 7]
                } else {
                    r3() * 2.4 - 1.2
                };
                let found = query_matches_brute_force(&grid, &points, p);
                assert!(
                    q % 4 != 0 || found > 0,
                    "radius {radius}, query {q} finds itself"
                );
            }
        }
        let empty = HashGrid::build(Vec::new(), 0.1);
        empty.query(Vec3::ZERO, |_| panic!("nothing to find"));
    }

    /// Cells past i32's range (points 1e4 apart at a radius of 1e-6: cell coordinates up to
    /// 1e10, and queries far below the points' corner, down to −1e10): queries still find
    /// exactly the points within the radius, without an overflow (a panic where overflow
    /// checks are on, as in `cargo test`; `cargo test --release` wraps, so there this test
    /// guards only the answers).
    #[test]
    fn cells_past_the_integer_range_are_handled() {
        let mut rng = Pcg32::new(5, 6);
        let mut r3 = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let radius = 1e-6;
        let mut points: Vec<Vec3> = Vec::new();
        for _ in 0..500 {
            let p = (r3() * 2.0 - 1.0) * 1e4;
            points.push(p);
            points.push(p + Vec3::new(0.0, 0.0, 0.5e-3)); // rounds to p or an ulp (≫ r) away
            points.push(p); // the same point again: found
        }
        check_queries(
            &points,
            radius,
            (0..points.len()).step_by(3),
            Vec3::splat(2e4),
        );
    }

    /// Infinite and NaN points (which no query is within the radius of) leave the others
    /// spread over the buckets and found: one −∞ point used to move the grid's corner to −∞,
    /// put every cell at +∞, and so every point into one bucket that each query read whole;
    /// a NaN point between two groups reset the corner to the second group's, so that the
    /// first group's cells were negative, truncated the wrong way, and its merges missed.
    #[test]
    fn non_finite_points_do_not_crowd_or_hide_the_others() {
        let mut rng = Pcg32::new(7, 8);
        let mut r3 = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let mut points: Vec<Vec3> = (0..1000).map(|_| r3() - 1.0).collect();
        points.push(Vec3::new(f32::NAN, 0.5, 0.5));
        points.extend((0..1000).map(|_| r3()));
        points.push(Vec3::splat(f32::NEG_INFINITY));
        points.push(Vec3::splat(f32::INFINITY));
        let finite = (0..2001).filter(|&i| i != 1000);
        let grid = check_queries(&points, 0.02, finite, Vec3::splat(3.0));
        let largest = grid.starts.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert!(
            largest < 20,
            "a bucket holds {largest} of {} points",
            points.len()
        );
    }

    /// Queries at `points[i]` for each i of `at`, and as far again at `points[i] − away`,
    /// each finding exactly what a brute-force search finds; returns the grid.
    fn check_queries(
        points: &[Vec3],
        radius: f32,
        at: impl Iterator<Item = usize>,
        away: Vec3,
    ) -> HashGrid {
        let grid = HashGrid::build(points.to_vec(), radius);
        for q in at {
            assert!(
                query_matches_brute_force(&grid, points, points[q]) > 0,
                "query {q}"
            );
            query_matches_brute_force(&grid, points, points[q] - away);
        }
        grid
    }

    /// Asserts that a query at `p` finds exactly the points a brute-force search finds within
    /// the grid's radius, each once; returns how many.
    fn query_matches_brute_force(grid: &HashGrid, points: &[Vec3], p: Vec3) -> usize {
        let r2 = grid.radius() * grid.radius();
        let mut found = Vec::new();
        grid.query(p, |i| found.push(i));
        found.sort_unstable();
        let expected: Vec<usize> = (0..points.len())
            .filter(|&i| (points[i] - p).length_squared() <= r2)
            .collect();
        assert_eq!(found, expected, "query at {p}, radius {}", grid.radius());
        found.len()
    }
}

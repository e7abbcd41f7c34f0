//! A balanced 3-d tree over points (Bentley 1975; Jensen's photon-map structure, "Realistic
//! Image Synthesis Using Photon Mapping", §6.2): built by median splits on the widest axis
//! into an implicit, pointer-free layout, with fixed-radius queries and the k nearest
//! neighbours. Photon mapping's lookup: `knn` needs its nearest-neighbour search; for
//! fixed-radius queries it is measured against the hash grid (`bidirlab bench`).

use glam::Vec3;

pub struct KdTree {
    /// Point indices in tree order: node `i` of the subtree over `order[lo..hi]` is its median.
    order: Vec<u32>,
    positions: Vec<Vec3>,
    /// Split axis of the node at each position of `order` (0, 1, 2).
    axes: Vec<u8>,
}

impl KdTree {
    pub fn build(positions: Vec<Vec3>) -> Self {
        let mut order: Vec<u32> = (0..positions.len() as u32).collect();
        let mut axes = vec![0u8; positions.len()];
        build_node(&positions, &mut order, &mut axes);
        KdTree {
            order,
            positions,
            axes,
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn memory_bytes(&self) -> usize {
        self.positions.len() * (12 + 4 + 1)
    }

    /// Calls `visit(i)` for every point `i` within `radius` of `p` (each once).
    pub fn query(&self, p: Vec3, radius: f32, mut visit: impl FnMut(usize)) {
        if !p.is_finite() {
            return;
        }
        let r2 = radius * radius;
        self.within(p, r2, 0, self.order.len(), &mut visit);
    }

    fn within(&self, p: Vec3, r2: f32, lo: usize, hi: usize, visit: &mut impl FnMut(usize)) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let i = self.order[mid] as usize;
        let q = self.positions[i];
        if (q - p).length_squared() <= r2 {
            visit(i);
        }
        let axis = self.axes[mid] as usize;
        let d = p[axis] - q[axis];
        let (near, far) = if d < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.within(p, r2, near.0, near.1, visit);
        if d * d <= r2 {
            self.within(p, r2, far.0, far.1, visit);
        }
    }

    /// The `k` points nearest to `p` within `max_radius` (all of them if there are fewer),
    /// written to `out` as (squared distance, index), farthest first.
    pub fn nearest(&self, p: Vec3, k: usize, max_radius: f32, out: &mut Vec<(f32, u32)>) {
        out.clear();
        if k == 0 || !p.is_finite() {
            return;
        }
        let mut bound = max_radius * max_radius;
        self.knn(p, k, &mut bound, 0, self.order.len(), out);
        out.sort_by(|a, b| b.0.total_cmp(&a.0));
    }

    /// Keeps `heap` as a max-heap on distance (`out` doubles as it) of at most k entries.
    fn knn(
        &self,
        p: Vec3,
        k: usize,
        bound: &mut f32,
        lo: usize,
        hi: usize,
        heap: &mut Vec<(f32, u32)>,
    ) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let i = self.order[mid];
        let q = self.positions[i as usize];
        let axis = self.axes[mid] as usize;
        let d = p[axis] - q[axis];
        let (near, far) = if d < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.knn(p, k, bound, near.0, near.1, heap);
        let d2 = (q - p).length_squared();
        if d2 <= *bound {
            push_bounded(heap, k, (d2, i));
            if heap.len() == k {
                *bound = heap[0].0;
            }
        }
        if d * d <= *bound {
            self.knn(p, k, bound, far.0, far.1, heap);
        }
    }
}

/// Inserts into a max-heap (by distance) holding at most k entries.
fn push_bounded(heap: &mut Vec<(f32, u32)>, k: usize, item: (f32, u32)) {
    if heap.len() < k {
        heap.push(item);
        let mut c = heap.len() - 1;
        while c > 0 {
            let parent = (c - 1) / 2;
            if heap[parent].0 >= heap[c].0 {
                break;
            }
            heap.swap(parent, c);
            c = parent;
        }
    } else if item.0 < heap[0].0 {
        heap[0] = item;
        let mut c = 0;
        loop {
            let (l, r) = (2 * c + 1, 2 * c + 2);
            let mut largest = c;
            if l < heap.len() && heap[l].0 > heap[largest].0 {
                largest = l;
            }
            if r < heap.len() && heap[r].0 > heap[largest].0 {
                largest = r;
            }
            if largest == c {
                break;
            }
            heap.swap(c, largest);
            c = largest;
        }
    }
}

/// Orders `order` so that its median splits the widest axis of its points, recursively.
fn build_node(positions: &[Vec3], order: &mut [u32], axes: &mut [u8]) {
    if order.len() <= 1 {
        return;
    }
    let (lo, hi) = order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| (lo.min(positions[i as usize]), hi.max(positions[i as usize])),
    );
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        positions[a as usize][axis].total_cmp(&positions[b as usize][axis])
    });
    axes[mid] = axis as u8;
    let (left, right) = order.split_at_mut(mid);
    let (left_axes, right_axes) = axes.split_at_mut(mid);
    build_node(positions, left, left_axes);
    build_node(positions, &mut right[1..], &mut right_axes[1..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Pcg32;

    fn cloud(n: usize) -> Vec<Vec3> {
        let mut rng = Pcg32::new(3, 7);
        (0..n)
            .map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1) * 2.0 - 1.0)
            .collect()
    }

    /// Fixed-radius queries find exactly what brute force finds.
    #[test]
    fn radius_queries_match_brute_force() {
        let points = cloud(3000);
        let tree = KdTree::build(points.clone());
        for (q, r) in [(0usize, 0.05f32), (17, 0.2), (99, 1e-6), (5, 10.0)] {
            let p = points[q] + Vec3::splat(0.01);
            let mut found = Vec::new();
            tree.query(p, r, |i| found.push(i));
            found.sort_unstable();
            let expected: Vec<usize> = (0..points.len())
                .filter(|&i| (points[i] - p).length_squared() <= r * r)
                .collect();
            assert_eq!(found, expected, "radius {r}");
        }
    }

    /// The k nearest are the k smallest distances, farthest first; with fewer points than k,
    /// all of them.
    #[test]
    fn nearest_neighbours_match_brute_force() {
        let points = cloud(2000);
        let tree = KdTree::build(points.clone());
        let mut out = Vec::new();
        for (q, k) in [(3usize, 1usize), (50, 7), (900, 64)] {
            let p = points[q] * 0.5;
            tree.nearest(p, k, f32::INFINITY, &mut out);
            let mut d: Vec<f32> = points.iter().map(|x| (*x - p).length_squared()).collect();
            d.sort_by(|a, b| a.total_cmp(b));
            let got: Vec<f32> = out.iter().rev().map(|x| x.0).collect();
            assert_eq!(got, d[..k].to_vec(), "k {k}");
        }
        let few = KdTree::build(points[..5].to_vec());
        few.nearest(Vec3::ZERO, 50, f32::INFINITY, &mut out);
        assert_eq!(out.len(), 5);
        KdTree::build(Vec::new()).nearest(Vec3::ZERO, 3, 1.0, &mut out);
        assert!(out.is_empty());
    }
}

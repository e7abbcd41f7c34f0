//! Where a shadow ray to an emitter may stop early: a ball round a convex emitter that holds
//! no other geometry.
//!
//! A shadow ray to a point on a small light far away walks the light's own subtree near its
//! end point, testing the emitter's triangles it then skips: on `veach-mis`, whose four sphere
//! lights are 1 280 triangles each, its shadow rays visited 6.2 nodes and 3.0 triangle blocks
//! against its closest-hit rays' 1.5 and 1.1. Two facts let the ray stop where it enters a
//! ball round the emitter instead, the largest one that holds nothing else:
//!
//! - Nothing but the emitter is inside the ball: it reaches out to the nearest other triangle
//!   (found here by testing every one), and holds the whole emitter.
//! - The emitter cannot block a segment to a point q on its front side. Let K be the
//!   intersection of the half-spaces behind its faces' planes; "convex" below means every
//!   vertex of the emitter lies in K, so the whole emitter does. The segment reaches q from in
//!   front of q's face, so every point of it before q lies in front of that plane, outside K,
//!   and meets no part of the emitter.
//!
//! So the part of the segment inside the ball can hold no blocker, and the answer of the
//! shortened query is the whole one's. An emitter is a connected piece of emissive triangles
//! (sharing vertex positions); each of its triangles' lights gets the piece's ball.

use crate::scene::Triangle;
use glam::Vec3;
use std::collections::HashMap;

/// A ball round an emitter with nothing else inside, as large as the nearest other triangle
/// allows; a radius of zero is no ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClearBall {
    pub center: Vec3,
    pub radius: f32,
}

/// The most vertex-against-plane and triangle tests spent on finding balls when a scene is
/// loaded: emitters past it get none, and their shadow rays walk to the end, as any other's. A
/// hostile file cannot make loading slow this way: 100 emissive triangles lifted off a
/// million-triangle height field, of which 20 get balls before the budget runs out, took 80 ms
/// (embedded in it, where each scan stops at the first triangle too near, 0.9 ms).
const WORK_BUDGET: u64 = 20_000_000;

impl ClearBall {
    pub const NONE: ClearBall = ClearBall {
        center: Vec3::ZERO,
        radius: 0.0,
    };

    /// How far back from the light point `p + distance·wi` (reached from `p` along the unit
    /// direction `wi`) the segment lies inside the ball: the length a shadow ray may leave
    /// untested. Zero without a ball, or when `p` is inside it.
    #[inline(always)]
    pub fn clear_distance(&self, p: Vec3, wi: Vec3, distance: f32) -> f32 {
        if self.radius <= 0.0 {
            return 0.0;
        }
        let oc = p - self.center;
        let along = oc.dot(wi);
        // The squared distance of the ball's centre from the line, from the perpendicular
        // itself rather than |oc|² − along², which cancels catastrophically for a small ball
        // far away.
        let off_line = (oc - along * wi).length_squared();
        let r2 = self.radius * self.radius;
        if oc.length_squared() <= r2 || off_line >= r2 {
            return 0.0;
        }
        let enter = -along - (r2 - off_line).sqrt();
        // Short of the entry by a few roundings of the quantities above, so that the cut
        // point lies inside the ball whatever the rounding.
        let rounding = 8.0 * f32::EPSILON * (oc.length() + distance + self.radius);
        (distance - enter - rounding).clamp(0.0, distance)
    }
}

/// For each triangle listed in `emissive` (indices into `triangles`), the ball of its piece,
/// or [`ClearBall::NONE`] where the piece is not convex or another triangle comes within its
/// own bounding ball.
pub fn clear_balls(triangles: &[Triangle], emissive: &[u32]) -> Vec<ClearBall> {
    let pieces = connected_pieces(triangles, emissive);
    let mut balls = vec![ClearBall::NONE; emissive.len()];
    let mut work = 0u64;
    for piece in pieces {
        let mut vertices: Vec<Vec3> = piece
            .iter()
            .flat_map(|&k| triangles[emissive[k] as usize].p)
            .collect();
        vertices.sort_by_key(|v| v.to_array().map(f32::to_bits));
        vertices.dedup();
        let cost = (piece.len() * vertices.len() + triangles.len()) as u64;
        if work + cost > WORK_BUDGET {
            continue;
        }
        work += cost;
        let (lo, hi) = vertices.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &v| (lo.min(v), hi.max(v)),
        );
        let center = 0.5 * (lo + hi);
        let radius = vertices
            .iter()
            .map(|&v| v.distance(center))
            .fold(0.0f32, f32::max);
        if !(radius > 0.0 && radius.is_finite()) {
            continue;
        }
        // Tolerances for the roundings of vertex positions (a few ulps of the coordinates)
        // and of the face planes.
        let scale = center.abs().max_element() + radius;
        let flat = 1e-5 * radius + 1e-6 * scale;
        let convex = piece.iter().all(|&k| {
            let t = &triangles[emissive[k] as usize];
            let n = t.cross().normalize();
            n.is_finite() && vertices.iter().all(|&v| (v - t.p[0]).dot(n) <= flat)
        });
        if !convex {
            continue;
        }
        // The ball reaches out to the nearest other triangle, less a slack for roundings (of
        // that distance, and of where a shadow ray's cut point falls), and must hold the whole
        // emitter: its own radius, the farthest vertex from the centre, plus the same slack.
        let members: std::collections::HashSet<u32> = piece.iter().map(|&k| emissive[k]).collect();
        // The nearest other triangle, each one's box tested first (a lower bound on its
        // distance), and the scan given up as soon as one comes within the emitter's own
        // bounding ball. Triangles the BVH leaves out (no area, or not finite: `Accel::build`)
        // block nothing.
        let slack = 1e-5 * scale;
        let too_near = (radius * (1.0 + 1e-3) + slack) * (1.0 + 1e-3);
        let mut nearest_other = f32::INFINITY;
        for (i, t) in triangles.iter().enumerate() {
            let (lo, hi) = (
                t.p[0].min(t.p[1]).min(t.p[2]),
                t.p[0].max(t.p[1]).max(t.p[2]),
            );
            let box_distance = (lo - center).max(center - hi).max(Vec3::ZERO).length();
            if !(box_distance < nearest_other) || members.contains(&(i as u32)) {
                continue;
            }
            let area = t.area();
            if !(area > 0.0 && area.is_finite() && t.p.iter().all(|p| p.is_finite())) {
                continue;
            }
            let d = closest_point_on_triangle(center, t.p).distance(center);
            // A NaN distance (from the roundings of a sliver) counts as touching the centre.
            nearest_other = if d >= 0.0 { nearest_other.min(d) } else { 0.0 };
            if nearest_other <= too_near {
                break;
            }
        }
        let clear = nearest_other / (1.0 + 1e-3) - slack;
        if clear.is_finite() && clear > radius * (1.0 + 1e-3) + slack {
            for &k in &piece {
                balls[k] = ClearBall {
                    center,
                    radius: clear,
                };
            }
        }
    }
    balls
}

/// The emissive triangles grouped into pieces joined by shared vertex positions: lists of
/// indices into `emissive`.
fn connected_pieces(triangles: &[Triangle], emissive: &[u32]) -> Vec<Vec<usize>> {
    // Union-find over the emissive triangles, joined through the first triangle seen at each
    // vertex position.
    let mut parent: Vec<usize> = (0..emissive.len()).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    let mut first_at: HashMap<[u32; 3], usize> = HashMap::new();
    for (k, &i) in emissive.iter().enumerate() {
        for p in triangles[i as usize].p {
            let key = p.to_array().map(f32::to_bits);
            let other = *first_at.entry(key).or_insert(k);
            let (a, b) = (root(&mut parent, k), root(&mut parent, other));
            parent[a] = b;
        }
    }
    let mut pieces: HashMap<usize, Vec<usize>> = HashMap::new();
    for k in 0..emissive.len() {
        let r = root(&mut parent, k);
        pieces.entry(r).or_default().push(k);
    }
    let mut pieces: Vec<Vec<usize>> = pieces.into_values().collect();
    // In scene order, so that the work budget falls on the same emitters every time.
    pieces.sort_by_key(|piece| piece[0]);
    pieces
}

/// The point of triangle `t` nearest to `p` (Ericson, "Real-Time Collision Detection", §5.1.5:
/// the Voronoi regions of the vertices, then of the edges, else the face).
fn closest_point_on_triangle(p: Vec3, [a, b, c]: [Vec3; 3]) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    a + ab * v + ac * w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::Light;

    /// `veach-mis`'s four sphere lights float well clear of the plates and the wall: each
    /// gets a ball that holds its sphere, keeps clear of every other triangle, and reaches
    /// well beyond the sphere (at least 1.5 times its radius; 2 for the largest light), which
    /// is what lets its shadow rays skip the light's subtree.
    #[test]
    fn veach_mis_sphere_lights_get_their_balls() {
        let scene = crate::scene::builtin::open("veach-mis").unwrap();
        let lights: Vec<(u32, ClearBall)> = scene
            .lights
            .iter()
            .filter_map(|l| match l {
                Light::Area {
                    triangle, clear, ..
                } => Some((*triangle, *clear)),
                _ => None,
            })
            .collect();
        assert_eq!(lights.len(), 5120);
        let mut distinct: Vec<ClearBall> = Vec::new();
        for (_, b) in &lights {
            if !distinct.contains(b) {
                distinct.push(*b);
            }
        }
        assert_eq!(distinct.len(), 4, "{distinct:?}");
        for ball in distinct {
            let inside: Vec<u32> = lights
                .iter()
                .filter(|(_, b)| *b == ball)
                .map(|(t, _)| *t)
                .collect();
            assert_eq!(inside.len(), 1280);
            let sphere_radius = inside
                .iter()
                .flat_map(|&t| scene.triangles[t as usize].p)
                .map(|v| v.distance(ball.center))
                .fold(0.0f32, f32::max);
            assert!(
                ball.radius > 1.5 * sphere_radius,
                "{ball:?}, {sphere_radius}"
            );
            for (i, t) in scene.triangles.iter().enumerate() {
                if !inside.contains(&(i as u32)) {
                    let d = closest_point_on_triangle(ball.center, t.p).distance(ball.center);
                    assert!(d > ball.radius, "triangle {i} at {d}, {ball:?}");
                }
            }
        }
    }

    /// A sphere light of radius 0.1 above a floor, with a small blocker 0.05 below the sphere:
    /// the ball reaches out to the blocker, and the shortened shadow rays from the floor find
    /// exactly the blocked segments that the whole ones do, the blocker's shadow included.
    fn sphere_light_scene(faces_outward: bool, blocker_at: f32) -> crate::scene::Scene {
        use crate::scene::{Material, SceneBuilder};
        use crate::Color;
        let mut b = SceneBuilder::new("sphere light");
        let light = b.add_material(Material::emissive(Color::ZERO, Color::splat(10.0)));
        let grey = b.add_material(Material::lambertian(Color::splat(0.5)));
        let centre = Vec3::new(0.0, 1.0, 0.0);
        for [p0, p1, p2] in crate::math::icosphere(2).triangles() {
            let [p0, p1, p2] = [p0, p1, p2].map(|p| centre + 0.1 * p);
            let p = if faces_outward {
                [p0, p1, p2]
            } else {
                [p0, p2, p1]
            };
            b.add_flat_triangle(p, light);
        }
        let floor =
            [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)].map(|(x, z)| Vec3::new(x, 0.0, z));
        b.add_flat_triangle([floor[0], floor[2], floor[1]], grey);
        b.add_flat_triangle([floor[0], floor[3], floor[2]], grey);
        let y = 1.0 - blocker_at;
        b.add_flat_triangle(
            [
                Vec3::new(-0.03, y, -0.03),
                Vec3::new(0.03, y, -0.03),
                Vec3::new(0.0, y, 0.04),
            ],
            grey,
        );
        b.build()
    }

    fn balls(scene: &crate::scene::Scene) -> Vec<ClearBall> {
        scene
            .lights
            .iter()
            .filter_map(|l| match l {
                Light::Area { clear, .. } => Some(*clear),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn shadow_rays_stopped_at_the_ball_find_the_same_blockers() {
        let scene = sphere_light_scene(true, 0.15);
        let all = balls(&scene);
        assert_eq!(all.len(), 320);
        let ball = all[0];
        assert!(all.iter().all(|b| *b == ball));
        // The blocker's nearest point is 0.15 from the centre, less the slack.
        assert!(ball.radius > 0.14 && ball.radius < 0.15, "{ball:?}");
        let mut tracer = crate::tracer::Tracer::new(&scene);
        let mut rng = crate::sampler::Pcg32::new(7, 1);
        let (mut cut, mut blocked, mut open) = (0u32, 0u32, 0u32);
        for _ in 0..20_000 {
            let p = Vec3::new(rng.next_f32() - 0.5, 0.0, rng.next_f32() - 0.5) * 0.6;
            let u =
                |rng: &mut crate::sampler::Pcg32| glam::Vec2::new(rng.next_f32(), rng.next_f32());
            let (u_select, u_light) = (u(&mut rng), u(&mut rng));
            let Some(ls) = crate::light::sample_li(&scene, p, u_select, u_light) else {
                continue;
            };
            let from = p + Vec3::Y * 1e-5;
            let whole = tracer.occluded(from, ls.point, NO_FLOOR, ls.triangle);
            let stopped = tracer.light_occluded(from, NO_FLOOR, &ls);
            assert_eq!(whole, stopped, "{p} to {}", ls.point);
            cut += (ls.clear_distance > 0.0) as u32;
            (blocked, open) = if whole {
                (blocked + 1, open)
            } else {
                (blocked, open + 1)
            };
        }
        // Every sample was cut short (the floor lies outside the ball), and some were blocked.
        assert_eq!(cut, blocked + open);
        assert!(
            blocked > 100 && open > 5_000,
            "{blocked} blocked, {open} open"
        );
    }

    /// The floor's triangles are not skipped: the rays start above it.
    const NO_FLOOR: u32 = u32::MAX;

    /// No ball where the proof does not hold: an emitter that faces inwards (not convex seen
    /// from its front), or one with another triangle inside its own bounding ball.
    #[test]
    fn no_ball_for_inward_emitters_or_crowded_ones() {
        assert!(balls(&sphere_light_scene(false, 0.15))
            .iter()
            .all(|b| *b == ClearBall::NONE));
        assert!(balls(&sphere_light_scene(true, 0.09))
            .iter()
            .all(|b| *b == ClearBall::NONE));
        // Two triangles folded towards each other's fronts, a concave emitter.
        let t = |p: [Vec3; 3]| Triangle {
            p,
            n: [Vec3::Y; 3],
            uv: [glam::Vec2::ZERO; 3],
            material: 0,
        };
        let fold = [
            t([Vec3::ZERO, Vec3::X, Vec3::new(0.0, 0.0, -1.0)]),
            t([
                Vec3::ZERO,
                Vec3::new(0.0, 0.0, -1.0),
                Vec3::new(-1.0, 1.0, 0.0),
            ]),
        ];
        let n0 = fold[0].cross();
        assert!(
            (fold[1].p[2] - fold[0].p[0]).dot(n0) > 0.0,
            "the fold is concave"
        );
        assert_eq!(clear_balls(&fold, &[0, 1]), vec![ClearBall::NONE; 2]);
    }

    /// On `veach-mis`, shadow rays from the plates and the wall to the sphere lights, whole and
    /// stopped at the ball: they agree, except for about one in 10 000 that grazes a sphere
    /// near its outline and that the whole ray finds blocked by a neighbour of the triangle it
    /// aims at, within a few thousandths of its length of the end. That is rounding: the
    /// sampled point, interpolated in f32, lies a few ulps inside the sphere, and at a grazing
    /// angle the ray meets the neighbour's plane well before it. In exact arithmetic the sphere
    /// cannot block a ray to its own front, which is the stopped ray's answer.
    #[test]
    fn veach_mis_shadow_rays_agree_but_for_the_spheres_own_grazing_hits() {
        let scene = crate::scene::builtin::open("veach-mis").unwrap();
        let mut tracer = crate::tracer::Tracer::new(&scene);
        let mut rng = crate::sampler::Pcg32::new(3, 5);
        let receivers: Vec<u32> = (0..scene.triangles.len() as u32)
            .filter(|&i| scene.triangle_light[i as usize] == u32::MAX)
            .collect();
        let (mut samples, mut cut, mut differ) = (0u32, 0u32, 0u32);
        for _ in 0..400_000 {
            let tri =
                receivers[(rng.next_f32() * receivers.len() as f32) as usize % receivers.len()];
            let t = &scene.triangles[tri as usize];
            let b =
                crate::math::square_to_triangle(glam::Vec2::new(rng.next_f32(), rng.next_f32()));
            let p = t.p[0] * (1.0 - b.x - b.y) + t.p[1] * b.x + t.p[2] * b.y;
            let u = glam::Vec2::new(rng.next_f32(), rng.next_f32());
            let Some(ls) = crate::light::sample_li(
                &scene,
                p,
                u,
                glam::Vec2::new(rng.next_f32(), rng.next_f32()),
            ) else {
                continue;
            };
            let from = crate::accel::offset_origin(p, scene.geometric_normals[tri as usize], ls.wi);
            let whole = tracer.occluded(from, ls.point, tri, ls.triangle);
            let stopped = tracer.light_occluded(from, tri, &ls);
            samples += 1;
            cut += (ls.clear_distance > 0.0) as u32;
            if whole != stopped {
                differ += 1;
                assert!(whole, "only the whole ray can be blocked by more");
                let skip = |x: u32, _, _| x != tri && x != ls.triangle;
                let hit = scene
                    .accel
                    .intersect_where(from, ls.point - from, 1.0, tri, &skip)
                    .expect("a blocker");
                assert!(
                    scene.triangle_light[hit.triangle as usize] != u32::MAX && hit.t > 0.999,
                    "{p} to {}: blocked by triangle {} at t = {}",
                    ls.point,
                    hit.triangle,
                    hit.t
                );
            }
        }
        // 186 481 samples, all cut short, 23 answers differ (2026-12-25).
        assert!(
            samples > 150_000 && cut == samples,
            "{cut} of {samples} cut"
        );
        assert!(differ < samples / 1000, "{differ} of {samples} differ");
    }
}

//! Where on the image an emitter can be seen straight from the camera. Light tracing's one
//! camera-side term is a camera ray that lands on an emitter; through a pixel whose rays can
//! only meet surfaces that do not emit, that ray finds nothing to add, so `light` traces it
//! only through the image tiles an emissive triangle's projection may cover. In `cornell-box`
//! the ceiling light covers about 3% of the image: the other 97% of those rays (one of the
//! 7.3 rays of a sample) were traced for nothing.
//!
//! The test is conservative, never approximate: a camera ray leaves the pinhole in front of
//! the camera (every direction of the image has a positive cosine with its axis), so it meets
//! a triangle at a point that projects to where the ray started on the raster. A triangle
//! wholly in front of the camera projects to the triangle of its projected vertices, whose
//! bounding rectangle, widened by a pixel against rounding, holds every raster position whose
//! ray can meet it. A triangle that reaches the camera's plane could project anywhere, and
//! covers the whole image; one wholly behind it covers nothing. Emission is one-sided
//! (`SCENES.md`), and a triangle's plane puts the pinhole on one side of it, so a triangle
//! whose back faces the camera is never seen emitting.

use crate::camera::CameraView;
use crate::light::Light;
use crate::scene::Scene;
use glam::Vec2;

/// Side of a tile in pixels: a finer mask would skip a few more rays at a light's outline,
/// and cost a larger mask and more work per emitter to fill it.
const TILE: u32 = 8;

/// The image tiles through which some emitter may be seen directly, for one camera view.
#[derive(Clone, Debug)]
pub struct EmitterFootprint {
    tiles_x: u32,
    tiles_y: u32,
    covered: Vec<bool>,
}

impl EmitterFootprint {
    /// Projects every emissive triangle of `scene` through `view`. Its cost is one projection
    /// per emissive triangle and one write per tile its rectangle covers; once the writes pass
    /// eight times the tile count plus sixteen per emitter (thousands of emitters each covering
    /// much of the image) the whole image is marked and the rest are not projected. The share
    /// per emitter keeps a finely tessellated lamp (veach-mis's spheres: thousands of
    /// triangles of a tile or two each) from tripping it.
    pub fn new(scene: &Scene, view: &CameraView) -> Self {
        let width = (view.size.x as u32).max(1);
        let height = (view.size.y as u32).max(1);
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        let mut footprint = EmitterFootprint {
            tiles_x,
            tiles_y,
            covered: vec![false; (tiles_x * tiles_y) as usize],
        };
        let budget = 8 * footprint.covered.len() + 16 * scene.lights.len();
        let mut writes = 0usize;
        for light in &scene.lights {
            let Light::Area { triangle, .. } = *light else {
                continue; // delta lights are never seen
            };
            let Some((x0, y0, x1, y1)) = footprint.tile_rect(scene, view, triangle) else {
                continue;
            };
            writes += ((x1 - x0 + 1) * (y1 - y0 + 1)) as usize;
            if writes > budget {
                footprint.covered.fill(true);
                break;
            }
            for ty in y0..=y1 {
                let row = (ty * tiles_x) as usize;
                footprint.covered[row + x0 as usize..=row + x1 as usize].fill(true);
            }
        }
        footprint
    }

    /// The inclusive tile rectangle that triangle `triangle` may be seen emitting through, or
    /// None when the camera cannot see its emitting side.
    fn tile_rect(
        &self,
        scene: &Scene,
        view: &CameraView,
        triangle: u32,
    ) -> Option<(u32, u32, u32, u32)> {
        let whole = Some((0, 0, self.tiles_x - 1, self.tiles_y - 1));
        let p = scene.triangles[triangle as usize].p;
        let normal = scene.geometric_normals[triangle as usize];
        let camera = &view.camera;
        let to_plane = p[0] - camera.position;
        // Seen from behind: no point of the plane emits towards the pinhole. The margin (a
        // cosine of 1e-4) leaves in a camera all but in the plane, where a ray's rounding
        // could pick either side.
        if to_plane.dot(normal) > 1e-4 * to_plane.length() {
            return None;
        }
        let depth = p.map(|v| (v - camera.position).dot(camera.forward));
        if depth.iter().all(|&z| z <= 0.0) {
            return None; // behind the camera, where no camera ray goes
        }
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for (v, z) in p.iter().zip(depth) {
            // Near the camera's plane the projection runs off to infinity (or across it).
            if !(z > 1e-6 * (*v - camera.position).length()) {
                return whole;
            }
            let Some(r) = view.project(*v).filter(|r| r.is_finite()) else {
                return whole;
            };
            lo = lo.min(r);
            hi = hi.max(r);
        }
        // A pixel of margin against rounding, then the tiles it touches, clamped to the image.
        let (lo, hi) = (lo - Vec2::ONE, hi + Vec2::ONE);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x >= view.size.x || lo.y >= view.size.y {
            return None; // off the image
        }
        let tile = |x: f32, tiles: u32| ((x.max(0.0) as u32) / TILE).min(tiles - 1);
        Some((
            tile(lo.x, self.tiles_x),
            tile(lo.y, self.tiles_y),
            tile(hi.x, self.tiles_x),
            tile(hi.y, self.tiles_y),
        ))
    }

    /// Whether a camera ray through raster position `raster` may meet an emitter's front.
    #[inline(always)]
    pub fn may_see_emitter(&self, raster: Vec2) -> bool {
        self.covers(raster.x.max(0.0) as u32, raster.y.max(0.0) as u32)
    }

    /// Whether some camera ray of pixel (x, y) may meet an emitter's front: its raster
    /// positions lie in [x, x + 1] × [y, y + 1] (the jitter's x + u can round up to x + 1), so
    /// the tiles of both ends on each axis are asked.
    #[inline(always)]
    pub fn pixel_may_see_emitter(&self, x: u32, y: u32) -> bool {
        self.covers(x, y)
            || self.covers(x + 1, y)
            || self.covers(x, y + 1)
            || self.covers(x + 1, y + 1)
    }

    /// Whether the tile holding whole-pixel position (x, y) is marked; positions past the
    /// image's edge belong to its last tile.
    #[inline(always)]
    fn covers(&self, x: u32, y: u32) -> bool {
        let tx = (x / TILE).min(self.tiles_x - 1);
        let ty = (y / TILE).min(self.tiles_y - 1);
        self.covered[(ty * self.tiles_x + tx) as usize]
    }

    /// The share of the image's tiles marked.
    pub fn covered_share(&self) -> f32 {
        self.covered.iter().filter(|&&c| c).count() as f32 / self.covered.len() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::NO_TRIANGLE;
    use crate::camera::Camera;
    use crate::scene::builtin;
    use crate::tracer::Tracer;
    use glam::Vec3;

    /// Every camera ray that meets an emitter's front passes through a marked tile: tested on
    /// every pixel of two built-in scenes at nine raster positions each (the corners of a
    /// pixel's box are where a rectangle's rounding would show, and x + 1 is where a jitter
    /// can round up to), asked both by raster position and by pixel; and the mask is small.
    #[test]
    fn every_camera_ray_that_sees_an_emitter_lies_in_a_marked_tile() {
        for (name, most) in [("cornell-box", 0.1), ("veach-mis", 0.2)] {
            let scene = builtin::open(name).unwrap();
            let size = Vec2::new(160.0, 120.0);
            let view = CameraView::new(scene.camera, size);
            let footprint = EmitterFootprint::new(&scene, &view);
            let rays = scene.camera.raster_to_rays(size);
            let mut tracer = Tracer::new(&scene);
            let mut seen = 0;
            for y in 0..size.y as u32 {
                for x in 0..size.x as u32 {
                    for offset in [0.0, 0.999, 1.0] {
                        for offset_y in [0.0, 0.999, 1.0] {
                            let raster = Vec2::new(x as f32 + offset, y as f32 + offset_y);
                            let dir = rays.direction(raster);
                            let Some(hit) = tracer.intersect(rays.origin, dir, NO_TRIANGLE) else {
                                continue;
                            };
                            let t = hit.triangle as usize;
                            if scene.triangle_light[t] != u32::MAX
                                && scene.geometric_normals[t].dot(dir) < 0.0
                            {
                                seen += 1;
                                assert!(footprint.may_see_emitter(raster), "{name} at {raster}");
                                assert!(
                                    footprint.pixel_may_see_emitter(x, y),
                                    "{name}: pixel ({x}, {y}) at {raster}"
                                );
                            }
                        }
                    }
                }
            }
            let share = footprint.covered_share();
            assert!(
                seen > 0,
                "{name}: no emitter in view, so nothing was tested"
            );
            assert!(share > 0.0 && share < most, "{name}: {share} of the tiles");
            // The pixel test asks at most four tiles: it passes a few more pixels than the
            // tiles' share, never most of the image.
            let pixels = (0..size.y as u32)
                .flat_map(|y| (0..size.x as u32).map(move |x| (x, y)))
                .filter(|&(x, y)| footprint.pixel_may_see_emitter(x, y))
                .count() as f32
                / (size.x * size.y);
            assert!(
                pixels >= share && pixels < 1.5 * most,
                "{name}: {pixels} of the pixels against {share} of the tiles"
            );
        }
    }

    /// The three cases the rectangle cannot serve: a light whose back faces the camera covers
    /// nothing, one wholly behind the camera nothing, one across the camera's plane everything.
    #[test]
    fn back_facing_behind_and_straddling_lights() {
        let mut scene = builtin::open("cornell-box").unwrap();
        let size = Vec2::new(64.0, 48.0);
        let share_from = |scene: &Scene, camera: Camera| {
            EmitterFootprint::new(scene, &CameraView::new(camera, size)).covered_share()
        };
        let camera = scene.camera;
        // One emissive triangle alone, so that the others' rectangles do not hide the cases.
        let Light::Area { triangle, .. } = scene.lights[0] else {
            panic!("cornell-box's first light is its ceiling");
        };
        let (p, normal) = (
            scene.triangles[triangle as usize].p,
            scene.geometric_normals[triangle as usize],
        );
        scene.lights.truncate(1);
        // Looking at the light from behind: its back faces the camera.
        let centre = p.iter().sum::<Vec3>() / 3.0;
        let behind = Camera::look_at(centre - normal, centre, Vec3::Z, 0.7);
        assert_eq!(share_from(&scene, behind), 0.0);
        // Seen from the front, it covers some tiles and not all.
        let front = Camera::look_at(centre + normal * 2.0, centre, Vec3::Z, 0.3);
        let share = share_from(&scene, front);
        assert!(share > 0.0 && share < 1.0, "{share}");
        // Turned away from the light: it is behind the camera.
        let away = Camera::look_at(
            camera.position,
            camera.position - camera.forward,
            Vec3::Y,
            0.7,
        );
        assert_eq!(share_from(&scene, away), 0.0);
        // The camera just under the light, inside its outline, looking along it and a little
        // down: part of the triangle lies behind the camera, part in front.
        let eye = centre + normal * 1e-3;
        let along = (p[0] - centre).normalize() + normal * 0.05;
        let level = Camera::look_at(eye, eye + along, -normal, 0.7);
        let depth = p.map(|v| (v - eye).dot(level.forward));
        assert!(depth.iter().any(|&z| z < 0.0) && depth.iter().any(|&z| z > 0.0));
        assert_eq!(share_from(&scene, level), 1.0);
    }
}

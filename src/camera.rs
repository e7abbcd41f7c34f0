//! The pinhole camera of `SCENES.md`: it looks down its local −Z, `yfov` is the vertical field
//! of view, the aspect is the render's width/height, and pixel (x, y) with y downward covers
//! [x, x+1) × [y, y+1) (box filter).

use glam::{Mat4, Vec2, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    /// World-space unit axes: right (+x), up (+y) and forward (−z of the camera).
    pub right: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
    pub yfov: f32,
}

impl Camera {
    /// From a node's world matrix (scale is removed) and a vertical field of view.
    pub fn from_matrix(world: Mat4, yfov: f32) -> Self {
        let position = world.transform_point3(Vec3::ZERO);
        let right = world.transform_vector3(Vec3::X).normalize_or(Vec3::X);
        let up0 = world.transform_vector3(Vec3::Y);
        let forward = world.transform_vector3(-Vec3::Z).normalize_or(-Vec3::Z);
        // Re-orthogonalise in case the matrix has shear.
        let up = (up0 - forward * up0.dot(forward)).normalize_or(Vec3::Y);
        let right = forward.cross(up).normalize_or(right);
        Camera {
            position,
            right,
            up,
            forward,
            yfov,
        }
    }

    pub fn look_at(position: Vec3, target: Vec3, up_hint: Vec3, yfov: f32) -> Self {
        let forward = (target - position).normalize_or(-Vec3::Z);
        let mut right = forward.cross(up_hint);
        if right.length_squared() < 1e-12 {
            right = forward.cross(Vec3::X);
        }
        let right = right.normalize();
        let up = right.cross(forward);
        Camera {
            position,
            right,
            up,
            forward,
            yfov,
        }
    }

    /// A camera on +Z that frames the bounding box (for scenes that have none).
    pub fn framing(min: Vec3, max: Vec3) -> Self {
        let center = 0.5 * (min + max);
        let radius = (0.5 * (max - min).length()).max(1e-3);
        let yfov = 40f32.to_radians();
        let distance = radius / (0.5 * yfov).sin();
        Camera::look_at(center + Vec3::Z * distance, center, Vec3::Y, yfov)
    }

    /// The unit direction through raster position `raster` (in pixels) of a `size` image.
    #[inline]
    pub fn direction(&self, raster: Vec2, size: Vec2) -> Vec3 {
        self.raster_to_rays(size).direction(raster)
    }

    /// The raster → direction map of a `size` image, with its constants worked out once.
    pub fn raster_to_rays(&self, size: Vec2) -> RasterRays {
        let tan_half = (0.5 * self.yfov).tan();
        let aspect = size.x / size.y;
        RasterRays {
            origin: self.position,
            // direction ∝ forward + (2x/w − 1)·tan·aspect·right + (1 − 2y/h)·tan·up
            per_x: self.right * (2.0 * tan_half * aspect / size.x),
            per_y: self.up * (-2.0 * tan_half / size.y),
            corner: self.forward - self.right * (tan_half * aspect) + self.up * tan_half,
        }
    }
}

/// The camera and one image size, with the constants they share worked out once: what the
/// light-path methods join every light vertex of a pass through (two `tan` calls a vertex were
/// 1–2% of `light`'s time).
#[derive(Clone, Copy, Debug)]
pub struct CameraView {
    pub camera: Camera,
    pub size: Vec2,
    tan_half: f32,
    /// The distance of an image plane on which every pixel of the image has unit area:
    /// h / (2 tan(yfov/2)) (square pixels; SmallVCM's `mImagePlaneDist`).
    pub image_plane_distance: f32,
}

impl CameraView {
    pub fn new(camera: Camera, size: Vec2) -> Self {
        let tan_half = (0.5 * camera.yfov).tan();
        CameraView {
            camera,
            size,
            tan_half,
            image_plane_distance: size.y / (2.0 * tan_half),
        }
    }

    /// Where a world point projects on the raster, if in front of the camera and inside the
    /// image: what a light-path vertex connects through.
    #[inline(always)]
    pub fn raster_position(&self, p: Vec3) -> Option<Vec2> {
        let r = self.project(p)?;
        let size = self.size;
        (r.x >= 0.0 && r.y >= 0.0 && r.x < size.x && r.y < size.y).then_some(r)
    }

    /// Where a world point projects on the raster's plane, inside the image or not; None when
    /// it is not in front of the camera.
    #[inline(always)]
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let (camera, size) = (&self.camera, self.size);
        let d = p - camera.position;
        let z = d.dot(camera.forward);
        if z <= 0.0 {
            return None;
        }
        let aspect = size.x / size.y;
        let sx = d.dot(camera.right) / (z * self.tan_half * aspect);
        let sy = d.dot(camera.up) / (z * self.tan_half);
        Some(Vec2::new(
            (sx + 1.0) * 0.5 * size.x,
            (1.0 - sy) * 0.5 * size.y,
        ))
    }

    /// Joins a world point to the camera: None when it is behind the camera or off the image.
    #[inline(always)]
    pub fn connect(&self, p: Vec3) -> Option<CameraConnection> {
        let raster = self.raster_position(p)?;
        let d = self.camera.position - p;
        let distance = d.length();
        if !(distance > 0.0) {
            return None;
        }
        let to_camera = d / distance;
        let cos_camera = -to_camera.dot(self.camera.forward);
        Some(CameraConnection {
            raster,
            to_camera,
            distance,
            cos_camera,
            pdf_dir: Camera::pdf_dir(self.image_plane_distance, cos_camera),
        })
    }
}

/// A point seen by the camera: where it lands on the raster, and the direction, distance and
/// angle that join it to the pinhole. What a light-path vertex connects through.
#[derive(Clone, Copy, Debug)]
pub struct CameraConnection {
    pub raster: Vec2,
    /// Unit direction from the point towards the pinhole.
    pub to_camera: Vec3,
    pub distance: f32,
    /// Cosine between the camera's forward axis and the direction into the camera.
    pub cos_camera: f32,
    /// Solid-angle density, at the pinhole, of the camera ray through this point when pixels are
    /// sampled uniformly with one sample per pixel (see [`Camera::pdf_dir`]).
    pub pdf_dir: f32,
}

impl Camera {
    /// Solid-angle density of a camera ray at angle θ to the axis when its raster position is
    /// uniform over a pixel: on the unit-pixel image plane at distance d the point is at
    /// distance d/cos θ and the plane is tilted by θ, so p(ω) = (d/cos θ)² / cos θ = d²/cos³θ.
    /// It is also the pinhole's importance per pixel times cos θ: W_e = d²/cos⁴θ, so that a
    /// light-path vertex's contribution to its pixel is β·f·|cos θ_surface|·W_e·cos θ / r²
    /// (pbrt-v4 §5.2.3, written per pixel; SmallVCM's `ConnectToCamera`).
    #[inline]
    pub fn pdf_dir(image_plane_distance: f32, cos_camera: f32) -> f32 {
        let d = image_plane_distance;
        if cos_camera <= 0.0 {
            0.0
        } else {
            d * d / (cos_camera * cos_camera * cos_camera)
        }
    }
}

/// Primary-ray directions for one image size: a point of the raster maps linearly onto the
/// image plane at distance 1.
#[derive(Clone, Copy, Debug)]
pub struct RasterRays {
    pub origin: Vec3,
    corner: Vec3,
    per_x: Vec3,
    per_y: Vec3,
}

impl RasterRays {
    #[inline]
    pub fn direction(&self, raster: Vec2) -> Vec3 {
        (self.corner + self.per_x * raster.x + self.per_y * raster.y).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_and_projection_are_inverse() {
        let cam = Camera::from_matrix(Mat4::from_translation(Vec3::new(0.0, 0.0, 3.9)), 0.686);
        let size = Vec2::new(320.0, 200.0);
        // The image centre looks down −Z.
        assert!((cam.direction(size * 0.5, size) - -Vec3::Z).length() < 1e-6);
        // The top edge is yfov/2 above the axis.
        let top = cam.direction(Vec2::new(160.0, 0.0), size);
        assert!((top.y.atan2(-top.z) - 0.343).abs() < 1e-4);
        for r in [Vec2::new(10.5, 20.25), Vec2::new(300.0, 150.0)] {
            let p = cam.position + cam.direction(r, size) * 2.7;
            let view = CameraView::new(cam, size);
            assert!((view.raster_position(p).unwrap() - r).length() < 1e-3);
        }
        let view = CameraView::new(cam, size);
        assert!(view.raster_position(cam.position + Vec3::Z).is_none());
    }

    /// The per-pixel direction density is right: with raster positions uniform over the whole
    /// image its density is p/(w·h), so E[w·h/p] is the solid angle the image covers, which for
    /// a rectangular pyramid of half-angles a, b is 4·asin(sin a · sin b).
    #[test]
    fn per_pixel_direction_density_matches_the_image_solid_angle() {
        let cam = Camera::look_at(Vec3::ZERO, -Vec3::Z, Vec3::Y, 0.9);
        let size = Vec2::new(40.0, 30.0);
        let view = CameraView::new(cam, size);
        let d = view.image_plane_distance;
        let rays = cam.raster_to_rays(size);
        let mut rng = crate::sampler::Pcg32::new(3, 3);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let r = Vec2::new(rng.next_f32() * size.x, rng.next_f32() * size.y);
            let cos = rays.direction(r).dot(cam.forward);
            sum += (size.x * size.y / Camera::pdf_dir(d, cos)) as f64;
        }
        let tan_b = (0.45f64).tan();
        let (a, b) = ((tan_b * 40.0 / 30.0).atan(), 0.45f64);
        let exact = 4.0 * (a.sin() * b.sin()).asin();
        assert!(
            (sum / n as f64 / exact - 1.0).abs() < 2e-3,
            "{} vs {exact}",
            sum / n as f64
        );
        // A connection finds the pixel the point projects to, and the way back to the pinhole.
        let p = Vec3::new(0.3, -0.2, -2.0);
        let c = view.connect(p).unwrap();
        assert!((p + c.to_camera * c.distance - cam.position).length() < 1e-5);
        let back = rays.direction(c.raster);
        assert!((back + c.to_camera).length() < 1e-5);
        assert!((c.cos_camera - back.dot(cam.forward)).abs() < 1e-6);
    }
}

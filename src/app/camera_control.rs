//! A camera a person can move: orbit around a pivot in front of it, or fly (WASD + mouse look),
//! with a field of view and a reset to the scene's own camera. Until it is moved it hands out no
//! camera at all, so the render uses the scene's exactly (roll included) and the settings stay
//! those of the command line.

use crate::camera::Camera;
use glam::Vec3;

#[derive(Clone, Debug, PartialEq)]
pub struct CameraControl {
    home: Camera,
    centre: Vec3,
    /// Size of the scene, for speeds and the nearest pivot distance.
    radius: f32,
    pub position: Vec3,
    /// Turn about +Y, radians; 0 looks down −Z.
    pub yaw: f32,
    /// Up/down, radians, kept short of the poles so "up" stays defined.
    pub pitch: f32,
    /// How far in front of the camera the orbit pivot is.
    pub pivot_distance: f32,
    pub yfov: f32,
    moved: bool,
}

const PITCH_LIMIT: f32 = 1.55;
/// Radians per point of mouse drag.
const TURN_PER_POINT: f32 = 0.006;

impl CameraControl {
    /// Starts at the scene's camera; the pivot sits at the depth of the scene's centre.
    pub fn new(home: Camera, centre: Vec3, radius: f32) -> Self {
        let f = home.forward.normalize_or(-Vec3::Z);
        let depth = (centre - home.position).dot(f);
        let radius = radius.max(1e-4);
        CameraControl {
            home,
            centre,
            radius,
            position: home.position,
            yaw: f.x.atan2(-f.z),
            pitch: f.y.clamp(-1.0, 1.0).asin().clamp(-PITCH_LIMIT, PITCH_LIMIT),
            pivot_distance: depth.max(0.1 * radius),
            yfov: home.yfov,
            moved: false,
        }
    }

    pub fn home(&self) -> Camera {
        self.home
    }

    pub fn radius(&self) -> f32 {
        self.radius
    }

    pub fn is_moved(&self) -> bool {
        self.moved
    }

    pub fn reset(&mut self) {
        *self = CameraControl::new(self.home, self.centre, self.radius);
    }

    pub fn forward(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * sy, sp, -cp * cy)
    }

    fn right(&self) -> Vec3 {
        self.forward().cross(Vec3::Y).normalize_or(Vec3::X)
    }

    /// The camera to render with: `None` while it is the scene's own.
    pub fn camera(&self) -> Option<Camera> {
        if !self.moved {
            return None;
        }
        let p = self.position;
        Some(Camera::look_at(p, p + self.forward(), Vec3::Y, self.yfov))
    }

    pub fn pivot(&self) -> Vec3 {
        self.position + self.forward() * self.pivot_distance
    }

    /// Left drag in orbit mode: the camera circles the pivot, which stays put.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        if dx == 0.0 && dy == 0.0 {
            return;
        }
        let pivot = self.pivot();
        self.turn(dx, dy);
        self.position = pivot - self.forward() * self.pivot_distance;
        self.moved = true;
    }

    /// Mouse look: the camera turns where it stands.
    pub fn look(&mut self, dx: f32, dy: f32) {
        if dx == 0.0 && dy == 0.0 {
            return;
        }
        self.turn(dx, dy);
        self.moved = true;
    }

    fn turn(&mut self, dx: f32, dy: f32) {
        self.yaw += dx * TURN_PER_POINT;
        self.pitch = (self.pitch - dy * TURN_PER_POINT).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }

    /// Flies by `local` (x right, y up, z forward; each in −1..1) for `dt` seconds at `speed`
    /// scene radii per second; the pivot travels along.
    pub fn fly(&mut self, local: Vec3, dt: f32, speed: f32) {
        if local == Vec3::ZERO || dt <= 0.0 {
            return;
        }
        let step = speed * self.radius * dt;
        self.position +=
            (self.right() * local.x + Vec3::Y * local.y + self.forward() * local.z) * step;
        self.moved = true;
    }

    /// Moves towards (`factor` < 1) or away from the pivot.
    pub fn dolly(&mut self, factor: f32) {
        if factor == 1.0 || !factor.is_finite() || factor <= 0.0 {
            return;
        }
        let pivot = self.pivot();
        self.pivot_distance =
            (self.pivot_distance * factor).clamp(0.01 * self.radius, 100.0 * self.radius);
        self.position = pivot - self.forward() * self.pivot_distance;
        self.moved = true;
    }

    pub fn set_yfov(&mut self, yfov: f32) {
        let yfov = yfov.clamp(1f32.to_radians(), 170f32.to_radians());
        if yfov != self.yfov {
            self.yfov = yfov;
            self.moved = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unmoved_is_the_scene_camera_and_orbit_keeps_the_pivot() {
        let home = Camera::look_at(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y, 0.7);
        let mut c = CameraControl::new(home, Vec3::ZERO, 1.0);
        assert_eq!(c.camera(), None);
        assert!((c.pivot() - Vec3::ZERO).length() < 1e-5);
        c.orbit(100.0, -40.0);
        let cam = c.camera().expect("moved");
        assert!(
            (cam.position.length() - 4.0).abs() < 1e-4,
            "stays on the sphere around the pivot"
        );
        assert!(
            (cam.forward - (-cam.position.normalize())).length() < 1e-4,
            "still looks at it"
        );
        c.fly(Vec3::Z, 1.0, 1.0);
        assert!((c.position.length() - 3.0).abs() < 1e-3);
        c.reset();
        assert_eq!(c.camera(), None);
        assert!((c.position - home.position).length() < 1e-6);
    }
}

//! bidirlab: a CPU light-transport laboratory.
//!
//! Data flows one way (see `ARCHITECTURE.md` in the shared folder):
//! glTF → [`scene::Scene`] (with its [`accel::Accel`]) → [`session::RenderSession`] driving an
//! [`integrators::Integrator`] pass after pass into a [`film::Film`], whose layer snapshots
//! feed the viewer, the command line and the metrics. Nothing in the core knows a window exists.

pub mod accel;
pub mod bsdf;
pub mod camera;
pub mod film;
pub mod image_io;
pub mod integrators;
pub mod interaction;
pub mod light;
pub mod math;
pub mod metrics;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod session;

#[cfg(feature = "viewer")]
pub mod app;

/// Linear RGB radiance (or throughput, or reflectance): one f32 per channel.
pub type Color = glam::Vec3;

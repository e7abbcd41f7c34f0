//! bidirlab: a CPU light-transport laboratory.
//!
//! Data flows one way (see `ARCHITECTURE.md` in the shared folder):
//! glTF → [`scene::Scene`] (with its [`accel::Accel`]) → [`session::RenderSession`] driving an
//! [`integrators::Integrator`] pass after pass ([`render`]: a light phase, then a camera
//! phase) into a [`film::Film`], whose layer snapshots feed the viewer, the command line and
//! the metrics. Integrators sit between the ray queries below them ([`tracer`]) and the pass
//! driver above; the light-path methods share [`path_vertex`]. Nothing in the core knows a
//! window exists.

// `!(x > 0.0)` is how this code says "not positive, or NaN": the point is that NaN fails it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod bench;
pub mod bsdf;
pub mod camera;
pub mod converge;
pub mod film;
pub mod hash_grid;
pub mod image_io;
pub mod integrators;
pub mod interaction;
pub mod kd_tree;
pub mod light;
pub mod math;
pub mod memory;
pub mod metrics;
pub mod pass;
pub mod path_vertex;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod session;
pub mod simd;
pub mod tracer;

#[cfg(feature = "viewer")]
pub mod app;

/// Whether the environment variable `name` is switched on: set, not empty and not "0". The
/// one reading of bidirlab's `BIDIRLAB_*` switches (`BIDIRLAB_PRINT_STATS`, `BIDIRLAB_NO_AVX2`).
pub fn env_flag(name: &str) -> bool {
    flag_value_is_on(std::env::var_os(name).as_deref())
}

fn flag_value_is_on(value: Option<&std::ffi::OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty() && v != "0")
}

/// Linear RGB radiance (or throughput, or reflectance): one f32 per channel.
pub type Color = glam::Vec3;

#[cfg(test)]
mod tests {
    use super::flag_value_is_on;
    use std::ffi::OsStr;

    #[test]
    fn a_flag_is_on_for_any_value_but_empty_and_zero() {
        assert!(!flag_value_is_on(None));
        assert!(!flag_value_is_on(Some(OsStr::new(""))));
        assert!(!flag_value_is_on(Some(OsStr::new("0"))));
        assert!(flag_value_is_on(Some(OsStr::new("1"))));
        assert!(flag_value_is_on(Some(OsStr::new("yes"))));
    }
}

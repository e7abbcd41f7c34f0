//! The integrators, one file per method, and the table that names them.
//!
//! An integrator turns one camera ray into one value per layer (layer 0 is the image). Each
//! declares its parameters once ([`params`]) and its layers; the session, the command line and
//! the viewer need nothing else to run, tune and show it.

pub mod params;
pub mod path;

use crate::render::Tracer;
use crate::sampler::Sampler;
use crate::Color;
use glam::Vec3;
use params::{ParamSpec, ParamValues};

pub trait Integrator: Send + Sync {
    /// Layer names; the first is always `image`, and the others are per-strategy views named
    /// `group/strategy` (e.g. `weighted/bsdf`), so a viewer can show a whole group as a grid.
    fn layers(&self) -> Vec<String>;

    /// Estimates the radiance arriving at `origin` from `-dir` (a ray leaving the camera, or a
    /// surface `skip`), adding each layer's value into `out`.
    fn radiance(
        &self,
        tracer: &mut Tracer,
        origin: Vec3,
        dir: Vec3,
        skip: u32,
        sampler: &mut Sampler,
        out: &mut [Color],
    );
}

/// A named integrator: its one-line summary, its parameters, and how to build it.
pub struct IntegratorInfo {
    pub name: &'static str,
    pub summary: &'static str,
    pub params: fn() -> Vec<ParamSpec>,
    pub build: fn(&ParamValues) -> Box<dyn Integrator>,
}

pub fn registry() -> &'static [IntegratorInfo] {
    &path::INTEGRATORS
}

pub fn names() -> Vec<&'static str> {
    registry().iter().map(|i| i.name).collect()
}

pub fn find(name: &str) -> Result<&'static IntegratorInfo, String> {
    registry().iter().find(|i| i.name == name).ok_or_else(|| {
        format!(
            "unknown integrator '{name}'; valid integrators: {}",
            names().join(", ")
        )
    })
}

/// Validates `given` parameters for integrator `name` and builds it.
pub fn create(
    name: &str,
    given: &[(String, String)],
) -> Result<(Box<dyn Integrator>, ParamValues), String> {
    let info = find(name)?;
    let values = ParamValues::new(&(info.params)(), given).map_err(|e| format!("{name}: {e}"))?;
    Ok(((info.build)(&values), values))
}

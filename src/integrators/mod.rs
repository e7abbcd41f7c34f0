//! The integrators, one file per method, and the table that names them.
//!
//! A pass of an integrator is two phases ([`crate::pass`]): [`Integrator::begin_pass`] runs
//! its light phase (nothing, for the forward methods) and returns the camera phase, which
//! turns one camera sample into one value per layer (layer 0 is the image) reading what the
//! light phase left. Each integrator declares its parameters once ([`params`]) and its layers;
//! the session, the command line and the viewer need nothing else to run, tune and show it.

pub mod bdpt;
pub mod light_tracing;
pub mod params;
pub mod path;
pub mod photon;
pub mod vcm;
pub mod vpl;

use crate::pass::{CameraSample, LightPhase};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;
use params::{ParamSpec, ParamValues};

pub trait Integrator: Send + Sync {
    /// Layer names; the first is always `image`, and the others are per-strategy views named
    /// `group/strategy` (e.g. `weighted/bsdf`), so a viewer can show a whole group as a grid.
    fn layers(&self) -> Vec<String>;

    /// Runs the light phase of a pass and returns its camera phase; None when the session
    /// asked the pass to stop during the light phase.
    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>>;
}

/// The camera phase of one pass.
pub trait CameraPhase: Sync {
    /// Estimates the radiance arriving at the camera along `sample`'s ray, adding each layer's
    /// value into `out`.
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    );

    /// Whether pixel (x, y)'s camera sample may add anything this pass. A phase that knows it
    /// cannot (light tracing's lights seen directly, away from every emitter) lets the pass
    /// skip drawing the sample, as a sample of zero in every layer: it moves no sum, only the
    /// pixel's count.
    #[inline(always)]
    fn may_contribute(&self, _x: u32, _y: u32) -> bool {
        true
    }
}

/// A forward method's camera phase is the integrator itself: its light phase is empty.
impl<T: CameraPhase> CameraPhase for &T {
    #[inline]
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        (**self).radiance(tracer, sample, sampler, out)
    }

    #[inline(always)]
    fn may_contribute(&self, x: u32, y: u32) -> bool {
        (**self).may_contribute(x, y)
    }
}

/// A named integrator: its one-line summary, its parameters, and how to build it.
#[derive(Clone, Copy)]
pub struct IntegratorInfo {
    pub name: &'static str,
    pub summary: &'static str,
    pub params: fn() -> Vec<ParamSpec>,
    pub build: fn(&ParamValues) -> Box<dyn Integrator>,
}

pub fn registry() -> &'static [IntegratorInfo] {
    static ALL: std::sync::OnceLock<Vec<IntegratorInfo>> = std::sync::OnceLock::new();
    ALL.get_or_init(|| {
        let mut all: Vec<IntegratorInfo> = path::INTEGRATORS.to_vec();
        all.push(light_tracing::INFO);
        all.push(bdpt::INFO);
        all.push(vcm::INFO);
        all.push(vpl::INFO);
        all.push(photon::INFO);
        all
    })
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

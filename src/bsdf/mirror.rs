//! The ideal mirror with a constant reflectance and no Fresnel term (`SCENES.md`):
//! f = R δ(ωi − reflect(ωo)) / |cos θi|.

use super::{reflect, BsdfSample};
use crate::Color;
use glam::Vec3;

#[inline]
pub fn sample(reflectance: Color, wo: Vec3) -> Option<BsdfSample> {
    let wi = reflect(wo);
    let c = wi.z.abs();
    if c == 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        f: reflectance / c,
        pdf: 1.0,
        delta: true,
        eta: 1.0,
    })
}

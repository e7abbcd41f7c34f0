//! The smooth dielectric interface: Fresnel reflection and Snell refraction, chosen in
//! proportion to the Fresnel reflectance (pbrt-v4 §9.3). `eta` is the interior over exterior
//! index of refraction; the front (+z) side is the exterior.

use super::{reflect, BsdfSample, TransportMode};
use crate::Color;
use glam::Vec3;

/// Unpolarised Fresnel reflectance for a ray arriving with cos θi = `cos_i` (positive on the
/// exterior side) at an interface with relative index `eta` (pbrt-v4 eq. 9.6).
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let (cos_i, eta) = if cos_i < 0.0 {
        (-cos_i, 1.0 / eta)
    } else {
        (cos_i, eta)
    };
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

#[inline]
pub fn sample(eta: f32, wo: Vec3, u: f32, mode: TransportMode) -> Option<BsdfSample> {
    if wo.z == 0.0 {
        return None;
    }
    let r = fresnel_dielectric(wo.z, eta);
    if u < r {
        let wi = reflect(wo);
        return Some(BsdfSample {
            wi,
            f: Color::splat(r / wi.z.abs()),
            pdf: r,
            delta: true,
            eta: 1.0,
        });
    }
    // Refraction: relative index seen from wo's side.
    let (eta_rel, n_sign) = if wo.z > 0.0 {
        (eta, 1.0)
    } else {
        (1.0 / eta, -1.0)
    };
    let cos_o = wo.z.abs();
    let sin2_t = (1.0 - cos_o * cos_o).max(0.0) / (eta_rel * eta_rel);
    if sin2_t >= 1.0 {
        return None; // total internal reflection, but then r = 1 and u < r above.
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let wi = Vec3::new(-wo.x / eta_rel, -wo.y / eta_rel, -n_sign * cos_t);
    let t = 1.0 - r;
    // Radiance is compressed by η² crossing into the denser medium; importance is not
    // (Veach 1997, §5.2).
    let scale = match mode {
        TransportMode::Radiance => 1.0 / (eta_rel * eta_rel),
        TransportMode::Importance => 1.0,
    };
    Some(BsdfSample {
        wi,
        f: Color::splat(t * scale / cos_t),
        pdf: t,
        delta: true,
        eta: eta_rel,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_limits() {
        // Normal incidence: ((η−1)/(η+1))² = 0.04 for glass.
        assert!((fresnel_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
        assert!((fresnel_dielectric(-1.0, 1.5) - 0.04).abs() < 1e-6);
        // Grazing: total reflection; beyond the critical angle inside: total internal reflection.
        assert!(fresnel_dielectric(1e-6, 1.5) > 0.999);
        assert_eq!(fresnel_dielectric(-0.3, 1.5), 1.0);
    }

    #[test]
    fn refraction_obeys_snell_and_energy() {
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let s = sample(1.5, wo, 0.99, TransportMode::Importance).unwrap();
        let sin_t = (s.wi.x * s.wi.x + s.wi.y * s.wi.y).sqrt();
        assert!((0.6 - 1.5 * sin_t).abs() < 1e-5 && s.wi.z < 0.0);
        // In importance mode a refracted weight is exactly 1 − F: energy is conserved.
        let r = fresnel_dielectric(0.8, 1.5);
        assert!((s.weight().x - 1.0).abs() < 1e-5 && (s.pdf - (1.0 - r)).abs() < 1e-6);
        let s2 = sample(1.5, wo, 0.99, TransportMode::Radiance).unwrap();
        assert!((s2.weight().x - 1.0 / 2.25).abs() < 1e-5);
    }
}

//! Scattering models, one file each, every one with `eval`, `sample` and `pdf` side by side.
//!
//! All directions are in the local shading frame whose +z is the surface's front normal (the
//! counter-clockwise geometric side). `wo` is the direction the path arrived from (towards the
//! camera for camera paths, towards the light for light paths) and `wi` the one it continues
//! along; [`TransportMode`] says which quantity travels, since refraction is not symmetric
//! (Veach 1997, §5.2). Opaque lobes reflect on both sides: they mirror both directions to the
//! side `wo` lies on.
//!
//! Delta lobes (mirror, smooth glass) return zero from `eval` and `pdf`; their `sample` gives the
//! discrete probability as `pdf` and `f` such that `f · |cos θi| / pdf` is the path weight, as in
//! pbrt-v4.

mod dielectric;
mod ggx;
mod lambert;
mod mirror;

pub use dielectric::fresnel_dielectric;

use crate::Color;
use glam::{Vec2, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    /// Camera paths: radiance flows from `wi` to `wo`.
    Radiance,
    /// Light paths: importance flows from `wi` to `wo`, i.e. light from `wo` to `wi`.
    Importance,
}

#[derive(Clone, Copy, Debug)]
pub enum Lobe {
    Lambert { albedo: Color },
    Mirror { reflectance: Color },
    Conductor { reflectance: Color, alpha: f32 },
    Dielectric { eta: f32 },
}

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    pub f: Color,
    pub pdf: f32,
    pub delta: bool,
    /// Relative index of refraction crossed (η of the side entered over the side left):
    /// 1 for reflection. Radiance carries 1/η² through a refraction, which Russian roulette
    /// must not read as lost energy (pbrt-v4 §13.2's etaScale).
    pub eta: f32,
}

impl BsdfSample {
    /// The throughput factor f·|cos θi|/pdf.
    #[inline]
    pub fn weight(&self) -> Color {
        self.f * (self.wi.z.abs() / self.pdf)
    }
}

impl Lobe {
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Lobe::Mirror { .. } | Lobe::Dielectric { .. })
    }

    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        match *self {
            Lobe::Lambert { albedo } => lambert::eval(albedo, wo, wi),
            Lobe::Conductor { reflectance, alpha } => ggx::eval(reflectance, alpha, wo, wi),
            Lobe::Mirror { .. } | Lobe::Dielectric { .. } => Color::ZERO,
        }
    }

    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Lobe::Lambert { .. } => lambert::pdf(wo, wi),
            Lobe::Conductor { alpha, .. } => ggx::pdf(alpha, wo, wi),
            Lobe::Mirror { .. } | Lobe::Dielectric { .. } => 0.0,
        }
    }

    #[inline(always)]
    fn sample(&self, wo: Vec3, u1: f32, u2: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        match *self {
            Lobe::Lambert { albedo } => lambert::sample(albedo, wo, u2),
            Lobe::Conductor { reflectance, alpha } => ggx::sample(reflectance, alpha, wo, u2),
            Lobe::Mirror { reflectance } => mirror::sample(reflectance, wo),
            Lobe::Dielectric { eta } => dielectric::sample(eta, wo, u1, mode),
        }
    }
}

/// A probabilistic mixture of at most three lobes (see `Material::bsdf` for the blend rule).
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    pub lobes: [Lobe; 3],
    pub weights: [f32; 3],
    pub count: usize,
}

impl Bsdf {
    pub fn single(lobe: Lobe) -> Self {
        Bsdf {
            lobes: [lobe; 3],
            weights: [1.0, 0.0, 0.0],
            count: 1,
        }
    }

    /// `(1 − w)·a + w·b`.
    pub fn mix(a: Lobe, b: Lobe, w: f32) -> Self {
        Bsdf {
            lobes: [a, b, b],
            weights: [1.0 - w, w, 0.0],
            count: 2,
        }
    }

    /// Mixes this BSDF with `other`, which gets probability `w`.
    pub fn mixed_with(mut self, other: Lobe, w: f32) -> Self {
        if self.count == 3 {
            return self;
        }
        for x in &mut self.weights[..self.count] {
            *x *= 1.0 - w;
        }
        self.lobes[self.count] = other;
        self.weights[self.count] = w;
        self.count += 1;
        self
    }

    /// True when every lobe is a delta: such a vertex cannot be connected to.
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.lobes[..self.count].iter().all(Lobe::is_delta)
    }

    /// f(wo, wi) of the non-delta lobes.
    #[inline(always)]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        let mut f = Color::ZERO;
        for i in 0..self.count {
            f += self.weights[i] * self.lobes[i].eval(wo, wi);
        }
        f
    }

    /// Solid-angle density with which [`Bsdf::sample`] returns `wi` (non-delta part).
    #[inline(always)]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let mut p = 0.0;
        for i in 0..self.count {
            p += self.weights[i] * self.lobes[i].pdf(wo, wi);
        }
        p
    }

    /// Picks a lobe by its weight with `u1`, reusing the rest of `u1` inside the lobe, then
    /// samples it. A non-delta result carries the whole mixture's f and pdf, so the estimate
    /// is the one-sample mixture estimator (Veach 1997, §9.2.3).
    #[inline(always)]
    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        if self.count == 1 {
            return self.lobes[0].sample(wo, u1, u2, mode);
        }
        let mut acc = 0.0;
        let mut chosen = self.count - 1;
        let mut u_rest = u1;
        for i in 0..self.count {
            let w = self.weights[i];
            if u1 < acc + w || i == self.count - 1 {
                chosen = i;
                u_rest = ((u1 - acc) / w.max(1e-20)).clamp(0.0, crate::sampler::ONE_MINUS_EPSILON);
                break;
            }
            acc += w;
        }
        let w = self.weights[chosen];
        if w <= 0.0 {
            return None;
        }
        let mut s = self.lobes[chosen].sample(wo, u_rest, u2, mode)?;
        if s.delta {
            s.f *= w;
            s.pdf *= w;
        } else {
            s.f = self.eval(wo, s.wi);
            s.pdf = self.pdf(wo, s.wi);
            if s.pdf <= 0.0 {
                return None;
            }
        }
        Some(s)
    }
}

/// Cosine of the local direction, with both mirrored to `wo`'s side: the helper the opaque
/// lobes use to reflect on both faces.
#[inline]
fn to_upper(wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
    if wo.z < 0.0 {
        (-wo, -wi)
    } else {
        (wo, wi)
    }
}

#[inline]
fn reflect(wo: Vec3) -> Vec3 {
    Vec3::new(-wo.x, -wo.y, wo.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{square_to_uniform_sphere, UNIFORM_SPHERE_PDF};
    use crate::sampler::Pcg32;

    fn lobes() -> Vec<Bsdf> {
        vec![
            Bsdf::single(Lobe::Lambert {
                albedo: Color::splat(0.7),
            }),
            Bsdf::single(Lobe::Conductor {
                reflectance: Color::splat(0.9),
                alpha: 0.3,
            }),
            Bsdf::single(Lobe::Conductor {
                reflectance: Color::ONE,
                alpha: 0.05,
            }),
            Bsdf::single(Lobe::Conductor {
                reflectance: Color::ONE,
                alpha: 1.0,
            }),
            Bsdf::mix(
                Lobe::Lambert {
                    albedo: Color::splat(0.5),
                },
                Lobe::Conductor {
                    reflectance: Color::ONE,
                    alpha: 0.2,
                },
                0.4,
            ),
        ]
    }

    /// Mean and standard error of a Monte Carlo estimator from its running sums.
    fn mean_se(sum: f64, sum_sq: f64, n: usize) -> (f64, f64) {
        let m = sum / n as f64;
        (m, ((sum_sq / n as f64 - m * m).max(0.0) / n as f64).sqrt())
    }

    /// `sample`, `eval` and `pdf` must describe the same distribution: the sampled f and pdf
    /// equal eval and pdf recomputed at the sampled direction, the pdf integrates to (at most)
    /// one, and ∫ f cos dωi estimated by importance sampling equals the estimate by uniform
    /// sphere sampling. The two uniform estimates are noisy for sharp lobes, so each is judged
    /// against its own standard error.
    #[test]
    fn sample_eval_and_pdf_agree() {
        let mut rng = Pcg32::new(11, 5);
        for bsdf in lobes() {
            for &cos_o in &[0.9f32, 0.5, 0.1, -0.6] {
                let sin_o = (1.0 - cos_o * cos_o).sqrt();
                let wo = Vec3::new(sin_o, 0.0, cos_o);
                let n = 400_000;
                let mut sums = [0.0f64; 6];
                for _ in 0..n {
                    let u = Vec2::new(rng.next_f32(), rng.next_f32());
                    if let Some(s) = bsdf.sample(wo, rng.next_f32(), u, TransportMode::Radiance) {
                        let f = bsdf.eval(wo, s.wi);
                        let pdf = bsdf.pdf(wo, s.wi);
                        assert!((f - s.f).abs().max_element() <= 1e-3 * (1.0 + f.max_element()));
                        assert!(
                            (pdf - s.pdf).abs() <= 1e-3 * (1.0 + pdf),
                            "{pdf} vs {}",
                            s.pdf
                        );
                        let w = s.weight().x as f64;
                        sums[0] += w;
                        sums[1] += w * w;
                    }
                    let wi = square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
                    let e = (bsdf.eval(wo, wi).x * wi.z.abs() / UNIFORM_SPHERE_PDF) as f64;
                    let p = (bsdf.pdf(wo, wi) / UNIFORM_SPHERE_PDF) as f64;
                    sums[2] += e;
                    sums[3] += e * e;
                    sums[4] += p;
                    sums[5] += p * p;
                }
                let (a, se_a) = mean_se(sums[0], sums[1], n);
                let (b, se_b) = mean_se(sums[2], sums[3], n);
                let (p, se_p) = mean_se(sums[4], sums[5], n);
                let label = format!("{bsdf:?} cos_o {cos_o}");
                assert!(
                    p <= 1.0 + 4.0 * se_p + 1e-3,
                    "{label}: pdf integrates to {p} ± {se_p}"
                );
                assert!(a <= 1.0 + 4.0 * se_a + 1e-4, "{label}: albedo {a} > 1");
                let tol = 4.0 * (se_a * se_a + se_b * se_b).sqrt() + 2e-3;
                assert!((a - b).abs() < tol, "{label}: {a} vs {b} (tolerance {tol})");
            }
        }
    }

    /// Delta lobes and mixtures with them: the mean sampled weight is the lobe's albedo
    /// (mirror: R; glass in importance mode: R + T = 1; radiance mode: R + T/η² entering), and
    /// a mixture's is the weighted sum of its parts'.
    #[test]
    fn delta_lobes_and_mixtures_conserve_what_they_should() {
        let mut rng = Pcg32::new(4, 4);
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let glass = Lobe::Dielectric { eta: 1.5 };
        let r = fresnel_dielectric(0.8, 1.5) as f64;
        let cases = [
            (
                Bsdf::single(Lobe::Mirror {
                    reflectance: Color::splat(0.9),
                }),
                TransportMode::Radiance,
                0.9,
            ),
            (Bsdf::single(glass), TransportMode::Importance, 1.0),
            (
                Bsdf::single(glass),
                TransportMode::Radiance,
                r + (1.0 - r) / 2.25,
            ),
            (
                Bsdf::mix(
                    Lobe::Lambert {
                        albedo: Color::splat(0.5),
                    },
                    Lobe::Mirror {
                        reflectance: Color::splat(0.9),
                    },
                    0.3,
                ),
                TransportMode::Radiance,
                0.7 * 0.5 + 0.3 * 0.9,
            ),
            (
                Bsdf::single(Lobe::Lambert {
                    albedo: Color::splat(0.5),
                })
                .mixed_with(glass, 0.25),
                TransportMode::Importance,
                0.75 * 0.5 + 0.25,
            ),
        ];
        for (bsdf, mode, expected) in cases {
            let n = 200_000;
            let (mut sum, mut sq) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let u = Vec2::new(rng.next_f32(), rng.next_f32());
                if let Some(s) = bsdf.sample(wo, rng.next_f32(), u, mode) {
                    let w = s.weight().x as f64;
                    sum += w;
                    sq += w * w;
                }
            }
            let (m, se) = mean_se(sum, sq, n);
            assert!(
                (m - expected).abs() < 4.0 * se + 1e-4,
                "{bsdf:?} {mode:?}: {m} vs {expected} ± {se}"
            );
        }
    }

    /// Helmholtz reciprocity of the non-delta lobes: f(wo, wi) = f(wi, wo).
    #[test]
    fn reflection_is_reciprocal() {
        let mut rng = Pcg32::new(2, 9);
        for bsdf in lobes() {
            for _ in 0..1000 {
                let a = square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
                let b = square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
                let (f1, f2) = (bsdf.eval(a, b), bsdf.eval(b, a));
                assert!((f1 - f2).abs().max_element() <= 1e-4 * (1.0 + f1.max_element()));
            }
        }
    }
}

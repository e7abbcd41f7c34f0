//! A surface point reached by a ray: position, geometric and shading frames, texture
//! coordinate and BSDF, with the world-space BSDF queries every integrator shares.
//!
//! Shading normals are handled as Veach describes (thesis §5.3): the lobes are evaluated in the
//! shading frame; a pair of directions whose sidedness differs between the geometric and the
//! shading normal is rejected (no light leaks through the true surface); and light paths carry
//! the adjoint correction |ωo·ns||ωi·ng| / (|ωo·ng||ωi·ns|) (eq. 5.19).

use crate::accel::{offset_origin, Hit};
use crate::bsdf::{Bsdf, TransportMode};
use crate::math::Frame;
use crate::scene::Scene;
use crate::Color;
use glam::{Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    pub p: Vec3,
    /// Unit geometric normal on the front (counter-clockwise) side.
    pub ng: Vec3,
    /// Shading frame: z is the interpolated normal, turned to `ng`'s side.
    pub shading: Frame,
    pub uv: Vec2,
    pub triangle: u32,
    pub bsdf: Bsdf,
}

/// A sampled continuation direction in world space.
#[derive(Clone, Copy, Debug)]
pub struct ScatterSample {
    pub wi: Vec3,
    /// f·|cos θi|/pdf, with the adjoint shading-normal correction on light paths.
    pub weight: Color,
    pub pdf: f32,
    pub delta: bool,
    /// Relative index of refraction crossed (1 for reflection); see [`crate::bsdf::BsdfSample`].
    pub eta: f32,
}

/// The shading normal a normal texture gives at a hit (glTF 2.0 §3.9.3): the texel, read as
/// (2·rgb − 1) with x and y times `scale`, in the tangent frame (t, w · (n × t), n) of the
/// interpolated normal `n` and tangent t (made orthogonal to n). Where there is no frame or
/// the mapped normal would cross the true surface (its side of `ng` differs from n's), `n` is
/// kept: a shading normal must never turn the surface around (Veach §5.3's guard handles what
/// remains between the two normals).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn normal_mapped(
    scene: &Scene,
    hit: &Hit,
    b: [f32; 3],
    n: Vec3,
    ng: Vec3,
    texture: &crate::scene::TextureRef,
    scale: f32,
    uv: Vec2,
) -> Vec3 {
    let Some(frame) = scene.tangents.get(hit.triangle as usize) else {
        return n;
    };
    let t = (frame[0].truncate() * b[0] + frame[1].truncate() * b[1] + frame[2].truncate() * b[2])
        .normalize_or_zero();
    let t = (t - n * n.dot(t)).normalize_or_zero();
    if t == Vec3::ZERO || n == Vec3::ZERO {
        return n;
    }
    let bitangent = n.cross(t) * frame[0].w;
    let texel = texture.color(uv, &scene.textures) * 2.0 - Vec3::ONE;
    let mapped =
        (t * (texel.x * scale) + bitangent * (texel.y * scale) + n * texel.z).normalize_or_zero();
    if mapped.dot(ng) * n.dot(ng) > 0.0 {
        mapped
    } else {
        n
    }
}

impl SurfaceInteraction {
    #[inline(always)]
    pub fn from_hit(scene: &Scene, hit: &Hit) -> Self {
        let tri = &scene.triangles[hit.triangle as usize];
        let b0 = 1.0 - hit.b1 - hit.b2;
        let p = tri.p[0] * b0 + tri.p[1] * hit.b1 + tri.p[2] * hit.b2;
        let ng = scene.geometric_normals[hit.triangle as usize];
        let mut ns = if tri.n[0] == tri.n[1] && tri.n[1] == tri.n[2] {
            tri.n[0] // flat shading: nothing to interpolate
        } else {
            (tri.n[0] * b0 + tri.n[1] * hit.b1 + tri.n[2] * hit.b2).normalize_or_zero()
        };
        let uv = tri.uv[0] * b0 + tri.uv[1] * hit.b1 + tri.uv[2] * hit.b2;
        let material = &scene.materials[tri.material as usize];
        if let Some((texture, scale)) = &material.normal_texture {
            ns = normal_mapped(
                scene,
                hit,
                [b0, hit.b1, hit.b2],
                ns,
                ng,
                texture,
                *scale,
                uv,
            );
        }
        if ns == Vec3::ZERO || !ns.is_finite() {
            ns = ng;
        } else if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        SurfaceInteraction {
            p,
            ng,
            shading: Frame::from_normal(ns),
            uv,
            triangle: hit.triangle,
            bsdf: material.bsdf(uv, &scene.textures),
        }
    }

    /// The surface at point `p` of triangle `triangle` with shading normal `ns` (already on the
    /// geometric normal's side) and texture coordinate `uv`: a stored path vertex brought back.
    #[inline]
    pub fn at(scene: &Scene, p: Vec3, triangle: u32, ns: Vec3, uv: Vec2) -> Self {
        let material = scene.material_of(triangle);
        SurfaceInteraction {
            p,
            ng: scene.geometric_normals[triangle as usize],
            shading: Frame::from_normal(ns),
            uv,
            triangle,
            bsdf: material.bsdf(uv, &scene.textures),
        }
    }

    /// Origin for a ray leaving this point along `dir`.
    #[inline]
    pub fn spawn_origin(&self, dir: Vec3) -> Vec3 {
        offset_origin(self.p, self.ng, dir)
    }

    /// True when `wo` and `wi` are on the same side of both normals or opposite sides of both.
    #[inline]
    fn sides_agree(&self, wo: Vec3, wi: Vec3) -> bool {
        let ns = self.shading.z;
        (wo.dot(self.ng) * wi.dot(self.ng) > 0.0) == (wo.dot(ns) * wi.dot(ns) > 0.0)
    }

    #[inline]
    fn adjoint_correction(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
        match mode {
            TransportMode::Radiance => 1.0,
            TransportMode::Importance => {
                let ns = self.shading.z;
                let den = wo.dot(self.ng).abs() * wi.dot(ns).abs();
                if den == 0.0 {
                    0.0
                } else {
                    wo.dot(ns).abs() * wi.dot(self.ng).abs() / den
                }
            }
        }
    }

    /// f(wo, wi)·|cos θi| (shading cosine), world directions, both pointing away from the surface.
    #[inline(always)]
    pub fn eval_cos(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Color {
        if !self.sides_agree(wo, wi) {
            return Color::ZERO;
        }
        let (lo, li) = (self.shading.to_local(wo), self.shading.to_local(wi));
        self.bsdf.eval(lo, li) * (li.z.abs() * self.adjoint_correction(wo, wi, mode))
    }

    /// f(wo, wi)·|cos θi| and the solid-angle density of sampling `wi` given `wo`, sharing
    /// their frame changes: what a light sample needs for its contribution and MIS weight.
    #[inline(always)]
    pub fn eval_cos_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Color, f32) {
        if !self.sides_agree(wo, wi) {
            return (Color::ZERO, 0.0);
        }
        let (lo, li) = (self.shading.to_local(wo), self.shading.to_local(wi));
        let f = self.bsdf.eval(lo, li) * (li.z.abs() * self.adjoint_correction(wo, wi, mode));
        (f, self.bsdf.pdf(lo, li))
    }

    /// f(wo, wi)·|cos θi| with the densities of sampling `wi` given `wo` (forward) and `wo`
    /// given `wi` (reverse), sharing their frame changes: what a connection of two sub-paths
    /// needs at each end, for its contribution and its MIS weight.
    #[inline(always)]
    pub fn eval_connection(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Color, f32, f32) {
        if !self.sides_agree(wo, wi) {
            return (Color::ZERO, 0.0, 0.0);
        }
        let (lo, li) = (self.shading.to_local(wo), self.shading.to_local(wi));
        let f = self.bsdf.eval(lo, li) * (li.z.abs() * self.adjoint_correction(wo, wi, mode));
        (f, self.bsdf.pdf(lo, li), self.bsdf.pdf(li, lo))
    }

    /// f(wo, wi) without the cosine, and the density of sampling `wi` given `wo`, for camera
    /// paths (radiance): what a density estimate at this point weighs an arriving photon by.
    #[inline(always)]
    pub fn eval_and_pdf(&self, wo: Vec3, wi: Vec3) -> (Color, f32) {
        if !self.sides_agree(wo, wi) {
            return (Color::ZERO, 0.0);
        }
        let (lo, li) = (self.shading.to_local(wo), self.shading.to_local(wi));
        (self.bsdf.eval(lo, li), self.bsdf.pdf(lo, li))
    }

    /// Solid-angle density of sampling `wi` given `wo`.
    #[inline(always)]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if !self.sides_agree(wo, wi) {
            return 0.0;
        }
        self.bsdf
            .pdf(self.shading.to_local(wo), self.shading.to_local(wi))
    }

    #[inline(always)]
    pub fn sample(
        &self,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
        mode: TransportMode,
    ) -> Option<ScatterSample> {
        let lo = self.shading.to_local(wo);
        let s = self.bsdf.sample(lo, u1, u2, mode)?;
        let wi = self.shading.to_world(s.wi);
        if !self.sides_agree(wo, wi) {
            return None;
        }
        let weight = s.weight() * self.adjoint_correction(wo, wi, mode);
        if !(weight.max_element() > 0.0) {
            return None;
        }
        Some(ScatterSample {
            wi,
            weight,
            pdf: s.pdf,
            delta: s.delta,
            eta: s.eta,
        })
    }
}

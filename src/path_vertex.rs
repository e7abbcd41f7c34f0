//! The path-vertex machinery every light-path method shares: sub-paths traced from the camera
//! and from the lights, the light vertices they leave, and the primitives that join the two —
//! connections (to the camera, t = 1; to a light, s = 1; between vertices; and a camera path
//! that finds a light, s = 0) and merging (Georgiev et al., "Light Transport Simulation with
//! Vertex Connection and Merging", SIGGRAPH Asia 2012; the equations cited as (n) are those
//! of Georgiev's technical report "Implementing Vertex Connection and Merging", 2012, which
//! SmallVCM follows).
//!
//! # MIS in O(1) per connection
//! A full path x₀ … x_k (x₀ on a light, x_k the camera) can be made by every split into s light
//! and t camera vertices; its MIS weight for one split needs, for every other split, the
//! ratio of the two strategies' path densities, a product of the vertices' reverse and
//! forward area densities p←(xᵢ)/p→(xᵢ). The technical report folds those products into three
//! running quantities per sub-path, updated at each vertex as the sub-path is traced
//! ([`SubPath`]: d^VCM, d^VC, d^VM, eqs. 31–36), so that a connection or a merge reads its
//! weight off its two end vertices (eqs. 37–47). The area densities themselves are never
//! stored: p→ enters as 1/pdf when the next direction is sampled, the distance and cosine of
//! the area conversion when the next vertex is hit, and p← as the reverse BSDF density.
//! Cosines in these conversions are taken against geometric normals (the area measure of the
//! real surface) everywhere, so every strategy sees the same densities and the weights of a
//! path sum to one; the shading normal's cosine stays in the throughput, as in the path
//! tracer. `mis` is x for the balance heuristic and x² for the power heuristic.
//!
//! Russian roulette here (as in the path tracer) judges the throughput and reweights it; it is
//! not part of the densities, so the weights still sum to one over the strategies.
//!
//! Delta lights (no s = 0 strategy: their d^VC is 0), delta BSDF lobes (d^VCM = 0 after a
//! specular bounce, and no connection or merge at a delta vertex) and the pinhole camera (no
//! t = 0 strategy) are in every weight.

use crate::accel::NO_TRIANGLE;
use crate::bsdf::TransportMode;
use crate::camera::Camera;
use crate::interaction::SurfaceInteraction;
use crate::light::{pdf_le, sample_le, sample_li, EmissionSample};
use crate::math::luminance;
use crate::sampler::Sampler;
use crate::scene::Scene;
use crate::tracer::Tracer;
use crate::Color;
use glam::{Vec2, Vec3};

/// The per-pass constants of the MIS weights: which strategies take part and how the merge
/// radius weighs connections against merges.
#[derive(Clone, Copy, Debug)]
pub struct MisConstants {
    /// 1: balance heuristic; 2: power heuristic.
    pub power: u32,
    /// Light sub-paths traced this pass (N): t = 1 connections and merges share them.
    pub light_paths: f32,
    /// Connections (bidirectional path tracing's strategies) take part.
    pub connect: bool,
    /// Merges (photon-mapping's strategies) take part.
    pub merge: bool,
    /// mis(1/η) when connecting, else 0, with η = π r² N (eq. 20 ff.: a merge is worth η
    /// connections).
    pub vc_factor: f32,
    /// mis(η) when merging, else 0.
    pub vm_factor: f32,
}

impl MisConstants {
    /// `radius` is this pass's merge radius (ignored without merging).
    pub fn new(power: u32, light_paths: usize, connect: bool, merge: bool, radius: f32) -> Self {
        let n = light_paths.max(1) as f32;
        let eta = std::f32::consts::PI * radius * radius * n;
        let mut m = MisConstants {
            power,
            light_paths: n,
            connect,
            merge,
            vc_factor: 0.0,
            vm_factor: 0.0,
        };
        if merge && eta > 0.0 {
            m.vm_factor = m.mis(eta);
            if connect {
                m.vc_factor = m.mis(1.0 / eta);
            }
        }
        m
    }

    /// The heuristic's power of a density or density ratio.
    #[inline(always)]
    pub fn mis(&self, x: f32) -> f32 {
        if self.power == 1 {
            x
        } else {
            x * x
        }
    }
}

/// A sub-path being traced, with its MIS quantities (SmallVCM's `SubPathState`).
#[derive(Clone, Copy, Debug)]
pub struct SubPath {
    pub origin: Vec3,
    pub dir: Vec3,
    /// The triangle the ray leaves, for the ray to skip.
    pub skip: u32,
    pub beta: Color,
    /// Segments of the sub-path once the ray being traced lands (1 for the first).
    pub length: u32,
    /// False only for a path that starts on a directional light: its first segment has no
    /// distance to square.
    pub finite: bool,
    /// Every bounce so far was specular (a camera path through glass and mirrors only; a
    /// light path that reaches a diffuse surface so is a caustic path).
    pub specular: bool,
    /// Product of η² over the refractions, so that Russian roulette judges β·η² (see the
    /// path tracer).
    pub eta_scale: f32,
    /// The throughput roulette compares against (β when the sub-path started).
    pub beta_start: f32,
    /// f·cos/pdf of the last bounce.
    pub last_weight: Color,
    pub d_vcm: f32,
    pub d_vc: f32,
    pub d_vm: f32,
}

/// A light sub-path's vertex as stored for the camera phase (SmallVCM's `PathVertex`): what a
/// connection, a merge, a virtual point light or a photon needs of it.
#[derive(Clone, Copy, Debug)]
pub struct LightVertex {
    pub p: Vec3,
    /// The surface's shading normal (turned to the geometric normal's side) and triangle: with
    /// the triangle's material they rebuild the BSDF ([`LightVertex::interaction`]).
    pub ns: Vec3,
    pub uv: Vec2,
    pub triangle: u32,
    /// Unit direction towards the previous vertex: where the light came from.
    pub wo: Vec3,
    /// Throughput from the light (the power the sub-path carries here, in W, before dividing
    /// by the number of light sub-paths).
    pub beta: Color,
    /// Segments from the light to this vertex (1: lit directly).
    pub length: u32,
    /// The light arrived through specular bounces only, at least one (L S+ D: Jensen's
    /// caustic photons).
    pub caustic: bool,
    pub d_vcm: f32,
    pub d_vc: f32,
    pub d_vm: f32,
}

impl LightVertex {
    /// The vertex's surface as the integrators query it.
    #[inline(always)]
    pub fn interaction(&self, scene: &Scene) -> SurfaceInteraction {
        SurfaceInteraction::at(scene, self.p, self.triangle, self.ns, self.uv)
    }
}

/// What a sub-path walk needs to know besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct WalkSettings {
    /// The camera the paths are joined to.
    pub view: CameraView,
    /// Longest full path, in segments (`SCENES.md`).
    pub max_depth: u32,
    /// Sub-path length from which Russian roulette may end the walk.
    pub rr_depth: u32,
    pub roulette: Roulette,
    pub mis: MisConstants,
}

/// How Russian roulette judges a sub-path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Roulette {
    /// On its throughput (the path tracer's rule): survive with min(β·η²/β_start, 0.95).
    Throughput,
    /// On the surface's reflectance along the bounce just taken (photon tracing, Jensen 2001
    /// §5.2: absorbed or scattered): survive with min(max(f·cos/pdf), 1), so that a photon's
    /// power stays what it was emitted with.
    Reflectance,
}

/// The camera as the light-path methods see it: its pinhole and the image's unit-pixel plane
/// ([`crate::camera::CameraView`]).
pub use crate::camera::CameraView;

/// Starts a light sub-path: an emitted ray, and its MIS quantities partially (eqs. 31–33;
/// the hit completes them).
#[inline(always)]
pub fn start_light_subpath(es: &EmissionSample, mis: &MisConstants) -> SubPath {
    let d_vcm = mis.mis(es.pdf_direct / es.pdf_emit);
    let d_vc = if es.delta {
        0.0 // a delta light can be connected to but never hit: no s = 0 strategy
    } else {
        let cos = if es.finite { es.cos_light } else { 1.0 };
        mis.mis(cos / es.pdf_emit)
    };
    SubPath {
        origin: es.origin,
        dir: es.dir,
        skip: es.triangle,
        beta: es.beta,
        length: 1,
        finite: es.finite,
        specular: true,
        eta_scale: 1.0,
        beta_start: es.beta.max_element(),
        last_weight: Color::ONE,
        d_vcm,
        d_vc,
        d_vm: d_vc * mis.vc_factor,
    }
}

/// Starts a camera sub-path along `dir` (eqs. 31–33 for the camera: its density is the
/// per-pixel direction density of [`Camera::pdf_dir`]).
#[inline(always)]
pub fn start_camera_subpath(view: &CameraView, dir: Vec3, mis: &MisConstants) -> SubPath {
    let cos = dir.dot(view.camera.forward);
    let pdf = Camera::pdf_dir(view.image_plane_distance, cos);
    SubPath {
        origin: view.camera.position,
        dir,
        skip: NO_TRIANGLE,
        beta: Color::ONE,
        length: 1,
        finite: true,
        specular: true,
        eta_scale: 1.0,
        beta_start: 1.0,
        last_weight: Color::ONE,
        d_vcm: mis.mis(mis.light_paths / pdf),
        d_vc: 0.0,
        d_vm: 0.0,
    }
}

impl SubPath {
    /// Completes the MIS quantities at the point the ray landed, `distance` away, with cosine
    /// `cos_in` between the surface's geometric normal and the arriving direction: the area
    /// conversion of the forward density (SmallVCM's update after each intersection).
    #[inline(always)]
    pub fn arrive(&mut self, distance: f32, cos_in: f32, mis: &MisConstants) {
        if self.length > 1 || self.finite {
            self.d_vcm *= mis.mis(distance * distance);
        }
        let c = mis.mis(cos_in.abs());
        self.d_vcm /= c;
        self.d_vc /= c;
        self.d_vm /= c;
    }

    /// Samples the next direction at `si` (arrived at from `wo`) and updates the MIS
    /// quantities for it (eqs. 34–36, specular case 53–55). False ends the sub-path.
    #[inline(always)]
    pub fn scatter(
        &mut self,
        si: &SurfaceInteraction,
        wo: Vec3,
        u_lobe: f32,
        u_dir: Vec2,
        mode: TransportMode,
        mis: &MisConstants,
    ) -> bool {
        let Some(s) = si.sample(wo, u_lobe, u_dir, mode) else {
            return false;
        };
        let cos_out = si.ng.dot(s.wi).abs();
        if s.delta {
            // The reverse density of a specular bounce equals the forward one.
            self.d_vcm = 0.0;
            let c = mis.mis(cos_out);
            self.d_vc *= c;
            self.d_vm *= c;
        } else {
            self.specular = false;
            let pdf_rev = si.pdf(s.wi, wo);
            let g = mis.mis(cos_out / s.pdf);
            self.d_vc = g * (self.d_vc * mis.mis(pdf_rev) + self.d_vcm + mis.vm_factor);
            self.d_vm = g * (self.d_vm * mis.mis(pdf_rev) + self.d_vcm * mis.vc_factor + 1.0);
            self.d_vcm = mis.mis(1.0 / s.pdf);
        }
        self.beta *= s.weight;
        self.last_weight = s.weight;
        self.eta_scale *= s.eta * s.eta;
        self.origin = si.spawn_origin(s.wi);
        self.dir = s.wi;
        self.skip = si.triangle;
        self.length += 1;
        true
    }

    /// Russian roulette (pbrt-v4 §13.1.5) once the sub-path is `rr_depth` long, by `rule`,
    /// reweighted. False ends the sub-path.
    #[inline(always)]
    pub fn roulette(&mut self, rule: Roulette, rr_depth: u32, u: f32) -> bool {
        if self.length > rr_depth {
            let survive = match rule {
                Roulette::Throughput => {
                    (self.beta.max_element() * self.eta_scale / self.beta_start).min(0.95)
                }
                Roulette::Reflectance => self.last_weight.max_element().min(1.0),
            };
            if !(u < survive) {
                return false;
            }
            self.beta /= survive;
        }
        luminance(self.beta) > 0.0
    }
}

/// Traces one light sub-path (the one light tracer every light-path method uses): emits a ray
/// from a light chosen by power, follows it through the scene in importance mode, and hands
/// each non-specular vertex to `visit` (with its full surface, for immediate connections) as
/// [`LightVertex`]. Vertices are produced up to `max_depth − 1` segments from the light, so
/// that any connection to the camera side stays within `max_depth`. Returns the emission, or
/// None when no light can emit.
pub fn trace_light_subpath<V: FnMut(&mut Tracer, &LightVertex, &SurfaceInteraction)>(
    tracer: &mut Tracer,
    sampler: &mut Sampler,
    walk: &WalkSettings,
    visit: V,
) -> Option<EmissionSample> {
    crate::simd::with_avx2(
        #[inline(always)]
        || light_subpath(tracer, sampler, walk, visit),
    )
}

/// [`trace_light_subpath`]'s walk, compiled twice (with and without AVX2 + FMA: see
/// [`crate::simd`]; the batched Sobol draw is AVX2 intrinsics).
#[inline(always)]
fn light_subpath(
    tracer: &mut Tracer,
    sampler: &mut Sampler,
    walk: &WalkSettings,
    mut visit: impl FnMut(&mut Tracer, &LightVertex, &SurfaceInteraction),
) -> Option<EmissionSample> {
    let scene = tracer.scene;
    let [u_select, u_pos, u_dir]: [Vec2; 3] = sampler.next_2d_array();
    let es = sample_le(scene, u_select, u_pos, u_dir)?;
    let mis = &walk.mis;
    let mut path = start_light_subpath(&es, mis);
    while let Some(hit) = tracer.intersect(path.origin, path.dir, path.skip) {
        let si = SurfaceInteraction::from_hit(scene, &hit);
        let wo = -path.dir;
        path.arrive(hit.t, si.ng.dot(wo), mis);
        if path.length >= walk.max_depth {
            break; // joined to anything, the path would be longer than max_depth
        }
        let [u_scatter, u_choices]: [Vec2; 2] = sampler.next_2d_array();
        if !si.bsdf.is_delta() {
            let v = LightVertex {
                p: si.p,
                ns: si.shading.z,
                uv: si.uv,
                triangle: si.triangle,
                wo,
                beta: path.beta,
                length: path.length,
                caustic: path.specular && path.length > 1,
                d_vcm: path.d_vcm,
                d_vc: path.d_vc,
                d_vm: path.d_vm,
            };
            visit(tracer, &v, &si);
        }
        if path.length + 2 > walk.max_depth {
            break;
        }
        if !path.scatter(
            &si,
            wo,
            u_choices.x,
            u_scatter,
            TransportMode::Importance,
            mis,
        ) {
            break;
        }
        if !path.roulette(walk.roulette, walk.rr_depth, u_choices.y) {
            break;
        }
    }
    Some(es)
}

/// One strategy's contribution to a pixel: its value without the MIS weight (already
/// multiplied by the camera sub-path's throughput, and visible), and its MIS weight.
#[derive(Clone, Copy, Debug)]
pub struct Contribution {
    pub value: Color,
    pub weight: f32,
}

impl Contribution {
    #[inline(always)]
    pub fn weighted(&self) -> Color {
        self.value * self.weight
    }
}

/// t = 1: joins light vertex `v` (its surface `si`) to the camera through the pinhole
/// (eqs. 46–47). Returns the pixel it lands on and its contribution to that pixel's estimate
/// for this pass, divided by the number of light sub-paths (so a pass's light sub-paths add
/// up to one sample per pixel of the splat image): w · β · f · |cos θ_s| · W_e cos θ_c / r² / N,
/// with W_e cos θ_c = d²/cos³θ_c on the unit-pixel image plane ([`Camera::pdf_dir`]).
///
/// `landing(raster)` is called as soon as the pixel is known, before the BSDF is evaluated
/// and the visibility ray traced, so that the caller can prefetch the splat buffer's pixel
/// ([`crate::film::SplatBuffer::prefetch`]): a random pixel of an image larger than the L2
/// cache, whose load was 8% of the light walk's time in `perf`.
#[inline(always)]
pub fn connect_to_camera(
    tracer: &mut Tracer,
    walk: &WalkSettings,
    v: &LightVertex,
    si: &SurfaceInteraction,
    landing: impl FnOnce(Vec2),
) -> Option<(Vec2, Contribution)> {
    let (view, mis) = (&walk.view, &walk.mis);
    let c = view.connect(v.p)?;
    if !(c.pdf_dir > 0.0) {
        return None;
    }
    landing(c.raster);
    let (f, _, pdf_rev) = si.eval_connection(v.wo, c.to_camera, TransportMode::Importance);
    if !(f.max_element() > 0.0) {
        return None;
    }
    // The camera's density of this vertex, in area measure: the per-pixel direction density
    // turned into area at the surface (SmallVCM's imageToSurfaceFactor).
    let pdf_camera_area = c.pdf_dir * si.ng.dot(c.to_camera).abs() / (c.distance * c.distance);
    let w_light = mis.mis(pdf_camera_area / mis.light_paths)
        * (mis.vm_factor + v.d_vcm + v.d_vc * mis.mis(pdf_rev));
    let value = v.beta * f * (c.pdf_dir / (c.distance * c.distance * mis.light_paths));
    let from = si.spawn_origin(c.to_camera);
    if tracer.occluded(from, view.camera.position, si.triangle, NO_TRIANGLE) {
        return None;
    }
    Some((
        c.raster,
        Contribution {
            value,
            weight: 1.0 / (w_light + 1.0),
        },
    ))
}

/// s = 1: a light sample from camera vertex `si` (arrived at from `wo`; next event estimation,
/// eqs. 44–45). Visibility tested.
#[inline(always)]
pub fn connect_to_light(
    tracer: &mut Tracer,
    mis: &MisConstants,
    path: &SubPath,
    si: &SurfaceInteraction,
    wo: Vec3,
    u_select: Vec2,
    u: Vec2,
) -> Option<Contribution> {
    let scene = tracer.scene;
    let ls = sample_li(scene, si.p, u_select, u)?;
    let (f, pdf_bsdf, pdf_rev) = si.eval_connection(wo, ls.wi, TransportMode::Radiance);
    if !(f.max_element() > 0.0 && ls.li.max_element() > 0.0 && ls.pdf > 0.0) {
        return None;
    }
    // BSDF sampling cannot hit a delta light: no s = 0 strategy against it.
    let w_light = if ls.delta {
        0.0
    } else {
        mis.mis(pdf_bsdf / ls.pdf)
    };
    // The emission density of the light's point towards `si`, in area measure at `si`, over
    // the density with which a light sample picks that point (selection cancels).
    let (pdf_emit, pdf_direct) = pdf_le(scene, ls.light, -ls.wi);
    let cos_here = si.ng.dot(ls.wi).abs();
    let dist2 = if ls.finite {
        ls.distance * ls.distance
    } else {
        1.0
    };
    let w_camera = mis.mis(pdf_emit * cos_here / (pdf_direct * dist2))
        * (mis.vm_factor + path.d_vcm + path.d_vc * mis.mis(pdf_rev));
    let from = si.spawn_origin(ls.wi);
    if tracer.light_occluded(from, si.triangle, &ls) {
        return None;
    }
    Some(Contribution {
        value: path.beta * f * ls.li / ls.pdf,
        weight: 1.0 / (w_light + 1.0 + w_camera),
    })
}

/// s ≥ 2 and t ≥ 2: joins camera vertex `si` (arrived at from `wo`) to light vertex `v`,
/// whose surface is `light_si` (eqs. 40–41). Visibility tested.
#[inline(always)]
pub fn connect_vertices(
    tracer: &mut Tracer,
    mis: &MisConstants,
    path: &SubPath,
    si: &SurfaceInteraction,
    wo: Vec3,
    v: &LightVertex,
    light_si: &SurfaceInteraction,
) -> Option<Contribution> {
    let d = v.p - si.p;
    let dist2 = d.length_squared();
    if !(dist2 > 0.0) {
        return None;
    }
    let dir = d / dist2.sqrt();
    let (f_camera, pdf_camera, pdf_camera_rev) =
        si.eval_connection(wo, dir, TransportMode::Radiance);
    if !(f_camera.max_element() > 0.0) {
        return None;
    }
    let (f_light, pdf_light, pdf_light_rev) =
        light_si.eval_connection(v.wo, -dir, TransportMode::Importance);
    if !(f_light.max_element() > 0.0) {
        return None;
    }
    // Each side's density of the other's vertex, in area measure there.
    let pdf_camera_area = pdf_camera * light_si.ng.dot(dir).abs() / dist2;
    let pdf_light_area = pdf_light * si.ng.dot(dir).abs() / dist2;
    let w_light =
        mis.mis(pdf_camera_area) * (mis.vm_factor + v.d_vcm + v.d_vc * mis.mis(pdf_light_rev));
    let w_camera = mis.mis(pdf_light_area)
        * (mis.vm_factor + path.d_vcm + path.d_vc * mis.mis(pdf_camera_rev));
    let from = si.spawn_origin(dir);
    let to = light_si.spawn_origin(-dir);
    if tracer.occluded(from, to, si.triangle, v.triangle) {
        return None;
    }
    Some(Contribution {
        value: path.beta * f_camera * f_light * v.beta / dist2,
        weight: 1.0 / (w_light + 1.0 + w_camera),
    })
}

/// s = 0: the camera sub-path's last ray (along `dir`) landed on emissive triangle `triangle`,
/// which sends `le` back along it (eq. 43). A light seen straight from the camera has weight 1.
#[inline(always)]
pub fn emission_hit(
    scene: &Scene,
    mis: &MisConstants,
    path: &SubPath,
    triangle: u32,
    le: Color,
    dir: Vec3,
) -> Contribution {
    let value = path.beta * le;
    if path.length == 1 {
        return Contribution { value, weight: 1.0 };
    }
    if !mis.connect {
        // Merging alone: only purely specular camera paths can find emitters; every other
        // path is the merges' to make.
        let weight = if path.specular { 1.0 } else { 0.0 };
        return Contribution { value, weight };
    }
    let light = scene.triangle_light[triangle as usize];
    let (pdf_emit, pdf_direct) = pdf_le(scene, light, -dir);
    let w_camera = mis.mis(pdf_direct) * path.d_vcm + mis.mis(pdf_emit) * path.d_vc;
    Contribution {
        value,
        weight: 1.0 / (1.0 + w_camera),
    }
}

/// Merging (eqs. 38–39): light vertex `v`, found within the merge radius of camera vertex
/// `si` (arrived at from `wo`), taken as if it lay at `si`. The value is f·β_light times the
/// camera sub-path's throughput; the caller applies the kernel, 1/(π r² N).
#[inline(always)]
pub fn merge(
    mis: &MisConstants,
    path: &SubPath,
    si: &SurfaceInteraction,
    wo: Vec3,
    v: &LightVertex,
) -> Option<Contribution> {
    let (f, pdf_dir) = si.eval_and_pdf(wo, v.wo);
    if !(f.max_element() > 0.0) {
        return None;
    }
    let pdf_rev = si.pdf(v.wo, wo);
    let w_light = v.d_vcm * mis.vc_factor + v.d_vm * mis.mis(pdf_dir);
    let w_camera = path.d_vcm * mis.vc_factor + path.d_vm * mis.mis(pdf_rev);
    Some(Contribution {
        value: path.beta * f * v.beta,
        weight: 1.0 / (w_light + 1.0 + w_camera),
    })
}

/// Which strategy made a contribution, in Veach's numbering: s light vertices and t camera
/// vertices (the camera itself counted), s + t − 1 segments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// s = 0: the camera path found a light; t = 1: a light vertex joined to the camera.
    Connection { s: u32, t: u32 },
    /// A light vertex s − 1 segments from the light merged with the camera path's last vertex
    /// (t camera vertices): s + t − 2 segments.
    Merge { s: u32, t: u32 },
}

impl Strategy {
    /// Segments of the full path.
    pub fn length(&self) -> u32 {
        match *self {
            Strategy::Connection { s, t } => s + t - 1,
            Strategy::Merge { s, t } => s + t - 2,
        }
    }
}

/// A pass's merging: the grid over its light vertices and the density-estimation kernel.
pub struct Merging<'a> {
    pub grid: &'a crate::hash_grid::HashGrid,
    pub vertices: &'a [LightVertex],
    /// The constant kernel over the radius-r disc, and the light sub-path count:
    /// 1/(π r² N).
    pub normalization: f32,
    /// Merge at the first non-specular camera vertex only, and stop there (progressive photon
    /// mapping's gather point).
    pub first_vertex_only: bool,
}

/// The camera half of a bidirectional pass (the camera loop of the technical report's
/// Algorithm 1): traces the camera sub-path of `sample` and, at each of its vertices,
/// evaluates every strategy that ends there — the emission its ray lands on (s = 0), a light
/// sample (s = 1), the joins to each vertex of its light sub-path `light_path` (s ≥ 2), and
/// with `merging` the merges with the light vertices within the radius — handing each
/// contribution to `sink`.
pub fn camera_strategies<S: FnMut(Strategy, Contribution)>(
    tracer: &mut Tracer,
    sampler: &mut Sampler,
    walk: &WalkSettings,
    dir: Vec3,
    light_path: &[LightVertex],
    merging: Option<&Merging>,
    sink: S,
) {
    crate::simd::with_avx2(
        #[inline(always)]
        || camera_walk(tracer, sampler, walk, dir, light_path, merging, sink),
    )
}

/// [`camera_strategies`]' walk, compiled with and without AVX2 + FMA.
#[inline(always)]
fn camera_walk(
    tracer: &mut Tracer,
    sampler: &mut Sampler,
    walk: &WalkSettings,
    dir: Vec3,
    light_path: &[LightVertex],
    merging: Option<&Merging>,
    mut sink: impl FnMut(Strategy, Contribution),
) {
    let scene = tracer.scene;
    let mis = &walk.mis;
    let mut path = start_camera_subpath(&walk.view, dir, mis);
    // The light sub-path's surfaces, rebuilt once for all the camera vertices that join them.
    let mut light_surfaces: [Option<SurfaceInteraction>; 16] = [None; 16];
    // A vertex's numbers are drawn one vertex ahead (see the path tracer).
    let mut u_vertex: [Vec2; 4] = sampler.next_2d_array();
    while let Some(hit) = tracer.intersect(path.origin, path.dir, path.skip) {
        let si = SurfaceInteraction::from_hit(scene, &hit);
        let wo = -path.dir;
        let [u_light, u_select, u_scatter, u_choices] = u_vertex;
        u_vertex = sampler.next_2d_array();
        path.arrive(hit.t, si.ng.dot(wo), mis);
        let t = path.length + 1;
        if scene.triangle_light[hit.triangle as usize] != u32::MAX && wo.dot(si.ng) > 0.0 {
            let le = scene.emission(hit.triangle, si.uv);
            let c = emission_hit(scene, mis, &path, hit.triangle, le, path.dir);
            sink(Strategy::Connection { s: 0, t }, c);
        }
        if path.length >= walk.max_depth {
            break;
        }
        if !si.bsdf.is_delta() {
            if mis.connect {
                if let Some(c) = connect_to_light(tracer, mis, &path, &si, wo, u_select, u_light) {
                    sink(Strategy::Connection { s: 1, t }, c);
                }
                for (k, v) in light_path.iter().enumerate() {
                    if v.length + path.length + 1 > walk.max_depth {
                        break; // the sub-path's vertices come in order of length
                    }
                    let rebuilt;
                    let light_si = match light_surfaces.get_mut(k) {
                        Some(cached) => &*cached.get_or_insert_with(|| v.interaction(scene)),
                        None => {
                            rebuilt = v.interaction(scene);
                            &rebuilt
                        }
                    };
                    if let Some(c) = connect_vertices(tracer, mis, &path, &si, wo, v, light_si) {
                        sink(Strategy::Connection { s: v.length + 1, t }, c);
                    }
                }
            }
            if let Some(m) = merging {
                // Inlined into the AVX2 walk: out of line, this closure ran the baseline
                // build (5% of `vcm`'s time).
                m.grid.query(
                    si.p,
                    #[inline(always)]
                    |i| {
                        let v = &m.vertices[i];
                        if v.length + path.length > walk.max_depth {
                            return;
                        }
                        if let Some(mut c) = merge(mis, &path, &si, wo, v) {
                            c.value *= m.normalization;
                            sink(Strategy::Merge { s: v.length + 1, t }, c);
                        }
                    },
                );
                if m.first_vertex_only {
                    break;
                }
            }
        }
        if !path.scatter(
            &si,
            wo,
            u_choices.x,
            u_scatter,
            TransportMode::Radiance,
            mis,
        ) {
            break;
        }
        if !path.roulette(walk.roulette, walk.rr_depth, u_choices.y) {
            break;
        }
    }
}

/// Where a camera path that follows specular bounces first meets a non-specular surface (the
/// gather point of instant radiosity and photon mapping).
#[derive(Clone, Copy, Debug)]
pub struct GatherPoint {
    pub si: SurfaceInteraction,
    /// Towards the camera side.
    pub wo: Vec3,
    /// Throughput of the specular chain from the camera.
    pub beta: Color,
    /// Segments from the camera.
    pub length: u32,
}

/// Traces the camera ray (`origin`, `dir`) through mirrors and glass to the first
/// non-specular surface, adding to `emission` the light it sees on the way (emitters seen
/// directly or through the specular chain: no other strategy of these methods can find it).
/// None when the path leaves the scene, is absorbed, or reaches `max_depth` first.
#[inline(always)]
pub fn first_diffuse_vertex(
    tracer: &mut Tracer,
    sampler: &mut Sampler,
    origin: Vec3,
    dir: Vec3,
    max_depth: u32,
    emission: &mut Color,
) -> Option<GatherPoint> {
    let scene = tracer.scene;
    let (mut origin, mut dir, mut skip) = (origin, dir, NO_TRIANGLE);
    let mut beta = Color::ONE;
    let mut length = 1;
    loop {
        let hit = tracer.intersect(origin, dir, skip)?;
        let si = SurfaceInteraction::from_hit(scene, &hit);
        let wo = -dir;
        if scene.triangle_light[hit.triangle as usize] != u32::MAX && wo.dot(si.ng) > 0.0 {
            *emission += beta * scene.emission(hit.triangle, si.uv);
        }
        if !si.bsdf.is_delta() {
            return Some(GatherPoint {
                si,
                wo,
                beta,
                length,
            });
        }
        if length >= max_depth {
            return None;
        }
        let [u_choices, u_dir]: [Vec2; 2] = sampler.next_2d_array();
        let s = si.sample(wo, u_choices.x, u_dir, TransportMode::Radiance)?;
        beta *= s.weight;
        origin = si.spawn_origin(s.wi);
        dir = s.wi;
        skip = hit.triangle;
        length += 1;
    }
}

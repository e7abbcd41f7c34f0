//! `vcm`: vertex connection and merging (Georgiev, Křivánek, Davidovič and Slusallek, "Light
//! Transport Simulation with Vertex Connection and Merging", SIGGRAPH Asia 2012). Each pass
//! traces `light_paths` light sub-paths and keeps their vertices; a hash grid over them is
//! built at this pass's radius. Each camera sub-path then joins its light sub-path at every
//! pair of vertices, as bidirectional path tracing does, and also merges at each of its
//! non-specular vertices with every light vertex within the radius (a photon-mapping density
//! estimate with a constant kernel over the disc, 1/(π r²)), all under one MIS: a merge is
//! worth η = π r² N connections (the technical report's eqs. 37–47, in `path_vertex`).
//!
//! The radius shrinks as r_i = r_1 · i^((α − 1)/2) for pass i = 1, 2, … (Knaus and Zwicker
//! 2011's schedule, as SmallVCM), so the merges' bias vanishes as the render progresses while
//! their variance grows slowly enough that the sum converges (α = 1 keeps the radius fixed).
//!
//! Modes: `vcm` (both), `bpm` (merging at every camera vertex, bidirectional photon mapping),
//! `ppm` (merging only at the first non-specular camera vertex, with weight 1: progressive
//! photon mapping, Hachisuka et al. 2008), `bpt` (connections only: the same estimator as
//! `bdpt`). Layers: the connections' and the merges' weighted contributions, which sum to the
//! image.

use super::bdpt::heuristic_param;
use super::params::{common_params, ParamKind, ParamSpec, ParamValues};
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::hash_grid::HashGrid;
use crate::pass::{CameraSample, LightPaths, LightPhase};
use crate::path_vertex::{
    camera_strategies, connect_to_camera, trace_light_subpath, LightVertex, Merging, MisConstants,
    Roulette, Strategy, WalkSettings,
};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Vcm,
    Bpm,
    Ppm,
    Bpt,
}

impl Mode {
    pub const NAMES: [&'static str; 4] = ["vcm", "bpm", "ppm", "bpt"];

    fn parse(s: &str) -> Mode {
        match s {
            "bpm" => Mode::Bpm,
            "ppm" => Mode::Ppm,
            "bpt" => Mode::Bpt,
            _ => Mode::Vcm,
        }
    }

    fn connects(self) -> bool {
        matches!(self, Mode::Vcm | Mode::Bpt)
    }

    fn merges(self) -> bool {
        self != Mode::Bpt
    }
}

pub struct Vcm {
    pub mode: Mode,
    pub max_depth: u32,
    pub rr_depth: u32,
    pub power: u32,
    /// Initial radius in world units; 0: 0.003 × the scene's bounding-sphere radius.
    pub radius: f32,
    pub alpha: f32,
    /// Light sub-paths per pass; 0: one per pixel.
    pub light_paths: usize,
}

/// The scene-relative default radius (SmallVCM's).
pub const DEFAULT_RADIUS_FACTOR: f32 = 0.003;

pub static INFO: IntegratorInfo = IntegratorInfo {
    name: "vcm",
    summary: "vertex connection and merging: bidirectional joins and photon merges under one MIS",
    params: || {
        let mut p = common_params();
        p.push(ParamSpec {
            name: "mode",
            kind: ParamKind::Choice(&Mode::NAMES),
            default: "vcm",
            help: "vcm: joins and merges; bpm: merges only; ppm: merges at the first diffuse camera vertex; bpt: joins only",
        });
        p.push(ParamSpec {
            name: "radius",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: "0",
            help: "initial merge radius in world units (0: 0.003 × the scene's bounding-sphere radius)",
        });
        p.push(ParamSpec {
            name: "alpha",
            kind: ParamKind::Float {
                min: 0.01,
                max: 1.0,
            },
            default: "0.75",
            help: "radius shrinking: r_i = r_1 · i^((alpha − 1)/2) at pass i (1 keeps it fixed)",
        });
        p.push(ParamSpec {
            name: "light_paths",
            kind: ParamKind::Int {
                min: 0,
                max: 10_000_000,
            },
            default: "0",
            help: "light sub-paths per pass (0: one per pixel)",
        });
        p.push(heuristic_param());
        p
    },
    build: |p: &ParamValues| {
        Box::new(Vcm {
            mode: Mode::parse(p.get("mode")),
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
            power: if p.get("heuristic") == "power" { 2 } else { 1 },
            radius: p.float("radius") as f32,
            alpha: p.float("alpha") as f32,
            light_paths: p.int("light_paths").max(0) as usize,
        })
    },
};

const IMAGE: usize = 0;
const CONNECTION: usize = 1;
const MERGING: usize = 2;

impl Vcm {
    /// The merge radius of pass `pass` (0-based) in a scene of bounding-sphere radius
    /// `scene_radius`.
    pub fn radius_at(&self, pass: u64, scene_radius: f32) -> f32 {
        let r1 = if self.radius > 0.0 {
            self.radius
        } else {
            DEFAULT_RADIUS_FACTOR * scene_radius
        };
        let i = (pass + 1) as f32;
        // Kept above 10⁻⁷ of the first radius... and of zero: a radius that underflows would
        // divide merges by zero.
        (r1 * i.powf(0.5 * (self.alpha - 1.0)))
            .max(1e-7 * r1)
            .max(f32::MIN_POSITIVE)
    }
}

struct VcmPass<'a> {
    vcm: &'a Vcm,
    walk: WalkSettings,
    light_paths: LightPaths<LightVertex>,
    grid: Option<HashGrid>,
    normalization: f32,
}

impl Integrator for Vcm {
    fn layers(&self) -> Vec<String> {
        ["image", "vcm/connection", "vcm/merging"]
            .map(String::from)
            .to_vec()
    }

    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        let count = if self.light_paths > 0 {
            self.light_paths
        } else {
            phase.pixel_count()
        };
        let (connect, merge) = (self.mode.connects(), self.mode.merges());
        let radius = self.radius_at(phase.pass, phase.scene.bounding_sphere().1);
        let walk = WalkSettings {
            view: phase.view,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            roulette: Roulette::Throughput,
            mis: MisConstants::new(self.power, count, connect, merge, radius),
        };
        let light_paths = phase.trace(count, |ctx, store| {
            trace_light_subpath(
                ctx.tracer,
                ctx.sampler,
                &walk,
                // Inlined, as in `light_tracing.rs` (7% of `bdpt`'s time ran out of line).
                #[inline(always)]
                |tracer, v, si| {
                    store.push(*v);
                    if connect {
                        if let Some((raster, c)) =
                            connect_to_camera(tracer, &walk, v, si, |raster| {
                                ctx.splats.prefetch(IMAGE, raster);
                                ctx.splats.prefetch(CONNECTION, raster);
                            })
                        {
                            ctx.splats.splat(IMAGE, raster, c.weighted());
                            ctx.splats.splat(CONNECTION, raster, c.weighted());
                        }
                    }
                },
            );
        })?;
        let grid = merge.then(|| {
            let mut positions = crate::memory::reuse();
            positions.extend(light_paths.items.iter().map(|v| v.p));
            HashGrid::build(positions, radius)
        });
        if phase.stopped() {
            return None;
        }
        Some(Box::new(VcmPass {
            vcm: self,
            walk,
            light_paths,
            grid,
            normalization: 1.0 / (PI * radius * radius * count as f32),
        }))
    }
}

impl CameraPhase for VcmPass<'_> {
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let ppm = self.vcm.mode == Mode::Ppm;
        let light_path = if self.walk.mis.connect {
            self.light_paths
                .path(sample.pixel as usize % self.light_paths.count().max(1))
        } else {
            &[]
        };
        let merging = self.grid.as_ref().map(|grid| Merging {
            grid,
            vertices: &self.light_paths.items,
            normalization: self.normalization,
            first_vertex_only: ppm,
        });
        camera_strategies(
            tracer,
            sampler,
            &self.walk,
            sample.dir,
            light_path,
            merging.as_ref(),
            |strategy, c| {
                let (layer, w) = match strategy {
                    Strategy::Connection { .. } => (CONNECTION, c.weighted()),
                    // Progressive photon mapping has one merge per path and no MIS.
                    Strategy::Merge { .. } if ppm => (MERGING, c.value),
                    Strategy::Merge { .. } => (MERGING, c.weighted()),
                };
                out[IMAGE] += w;
                out[layer] += w;
            },
        );
    }
}

//! `bdpt`: bidirectional path tracing (Veach 1997, ch. 10; Lafortune and Willems 1993). Every
//! pass traces one light sub-path per pixel and one camera sub-path per pixel; the camera
//! sub-path of pixel i is joined to light sub-path i at every pair of vertices, and every
//! light vertex is also joined to the camera (t = 1, splatted). Each full path of k segments
//! can so be made in k + 1 ways, (s, t) with s + t = k + 1 (s light vertices, t camera
//! vertices: s = 0 is a camera path that finds a light, s = 1 a light sample), and the
//! contributions are combined by multiple importance sampling over all of them, with the
//! balance or power heuristic, each weight computed in O(1) from the sub-paths' running
//! quantities (`path_vertex`; Georgiev 2012). This is vertex connection and merging without
//! merging: `vcm` with `mode=bpt` computes the same estimator.
//!
//! Per-strategy output, for paths up to `strategy_depth` segments: the MIS-weighted
//! contribution of each (s, t) (`weighted/s…t…`; they sum to the image), the same unweighted
//! (`unweighted/s…t…`: each alone is an unbiased estimate of all light carried by paths of its
//! length that the strategy can sample), and the weighted sum per length (`length/k`: "the
//! energy returned by paths of length k"). Strategies that cannot sample a path read zero for
//! it: s = 0 can never find a delta light; t = 1 cannot see through a specular surface (no
//! light vertex is stored at a specular vertex); s = 1 and the joins cannot pass through a
//! specular vertex at their ends. The (s, t) = (1, 1) split is not used: a light seen straight
//! from the camera is the s = 0 strategy's alone.

use super::params::{common_params, ParamKind, ParamSpec, ParamValues};
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::pass::{CameraSample, LightPaths, LightPhase};
use crate::path_vertex::{
    camera_strategies, connect_to_camera, trace_light_subpath, CameraView, Contribution,
    LightVertex, MisConstants, Roulette, Strategy, WalkSettings,
};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;

pub struct Bdpt {
    pub max_depth: u32,
    pub rr_depth: u32,
    /// 1 balance, 2 power.
    pub power: u32,
    pub strategy_depth: u32,
    layers: StrategyLayers,
}

/// The longest path length with per-strategy layers.
pub const MAX_STRATEGY_DEPTH: u32 = 10;

pub fn heuristic_param() -> ParamSpec {
    ParamSpec {
        name: "heuristic",
        kind: ParamKind::Choice(&["balance", "power"]),
        default: "balance",
        help: "how the strategies share a path: balance or power heuristic",
    }
}

pub static INFO: IntegratorInfo = IntegratorInfo {
    name: "bdpt",
    summary: "bidirectional path tracing: every join of a light and a camera sub-path, by MIS",
    params: || {
        let mut p = common_params();
        p.push(heuristic_param());
        p.push(ParamSpec {
            name: "strategy_depth",
            kind: ParamKind::Int {
                min: 0,
                max: MAX_STRATEGY_DEPTH as i64,
            },
            default: "5",
            help: "per-strategy (s, t) layers for paths up to this many segments (0: none; they cost memory)",
        });
        p
    },
    build: |p: &ParamValues| Box::new(Bdpt::from_params(p)),
};

/// Layer indices of the (s, t) strategies up to a path length.
#[derive(Clone, Debug)]
pub struct StrategyLayers {
    depth: u32,
    names: Vec<String>,
    /// `first[k]`: the weighted layer of (s = 0, t = k + 1); strategy s of length k is
    /// `first[k] + s` (for k = 1 only s = 0).
    first: Vec<usize>,
    strategies: usize,
    length_first: usize,
}

impl StrategyLayers {
    pub fn new(depth: u32) -> Self {
        let mut names = vec!["image".to_string()];
        let mut first = vec![0; depth as usize + 1];
        let mut strategies = Vec::new();
        for k in 1..=depth {
            first[k as usize] = 1 + strategies.len();
            // Length 1 (a light seen from the camera) has the s = 0 strategy only.
            let most = if k == 1 { 0 } else { k };
            for s in 0..=most {
                strategies.push((s, k + 1 - s));
            }
        }
        let label = |(s, t): (u32, u32)| format!("s{s}t{t}");
        names.extend(
            strategies
                .iter()
                .map(|&st| format!("weighted/{}", label(st))),
        );
        names.extend(
            strategies
                .iter()
                .map(|&st| format!("unweighted/{}", label(st))),
        );
        let length_first = names.len();
        names.extend((1..=depth).map(|k| format!("length/{k}")));
        StrategyLayers {
            depth,
            names,
            first,
            strategies: strategies.len(),
            length_first,
        }
    }

    pub fn names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Adds a contribution of strategy (s, t) to the image and, if the path is short enough,
    /// to its layers.
    #[inline]
    pub fn add(&self, out: &mut [Color], s: u32, t: u32, c: &Contribution) {
        let w = c.weighted();
        out[0] += w;
        let k = s + t - 1;
        if k >= 1 && k <= self.depth {
            let at = self.first[k as usize] + s as usize;
            out[at] += w;
            out[at + self.strategies] += c.value;
            out[self.length_first + k as usize - 1] += w;
        }
    }

    /// The layers a t = 1 contribution of `s` light vertices goes to (the image first).
    #[inline]
    pub fn splat_layers(&self, s: u32) -> Option<(usize, usize, usize)> {
        let k = s;
        (k >= 2 && k <= self.depth).then(|| {
            let at = self.first[k as usize] + s as usize;
            (at, at + self.strategies, self.length_first + k as usize - 1)
        })
    }
}

impl Bdpt {
    pub fn from_params(p: &ParamValues) -> Self {
        let strategy_depth = p.int("strategy_depth").clamp(0, MAX_STRATEGY_DEPTH as i64) as u32;
        Bdpt {
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
            power: if p.get("heuristic") == "power" { 2 } else { 1 },
            strategy_depth,
            layers: StrategyLayers::new(strategy_depth),
        }
    }

    fn walk(&self, view: CameraView, light_paths: usize) -> WalkSettings {
        WalkSettings {
            view,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            roulette: Roulette::Throughput,
            mis: MisConstants::new(self.power, light_paths, true, false, 0.0),
        }
    }
}

/// What the light phase leaves for the camera phase: the light sub-paths' vertices.
struct BdptPass<'a> {
    bdpt: &'a Bdpt,
    walk: WalkSettings,
    light_paths: LightPaths<LightVertex>,
}

impl Integrator for Bdpt {
    fn layers(&self) -> Vec<String> {
        self.layers.names()
    }

    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        let count = phase.pixel_count();
        let walk = self.walk(phase.view, count);
        let layers = &self.layers;
        let light_paths = phase.trace(count, |ctx, store| {
            trace_light_subpath(
                ctx.tracer,
                ctx.sampler,
                &walk,
                // Inlined, as in `light_tracing.rs` (7% of `bdpt`'s time ran out of line).
                #[inline(always)]
                |tracer, v, si| {
                    store.push(*v);
                    // t = 1: s = length + 1 light vertices joined to the camera.
                    let strategy_layers = layers.splat_layers(v.length + 1);
                    // Every layer the splat adds to is prefetched, not only the image: each is
                    // a random pixel of an image as large as the film.
                    let prefetch = |raster| {
                        ctx.splats.prefetch(0, raster);
                        if let Some((w, u, len)) = strategy_layers {
                            for layer in [w, u, len] {
                                ctx.splats.prefetch(layer, raster);
                            }
                        }
                    };
                    if let Some((raster, c)) = connect_to_camera(tracer, &walk, v, si, prefetch) {
                        ctx.splats.splat(0, raster, c.weighted());
                        if let Some((w, u, len)) = strategy_layers {
                            ctx.splats.splat(w, raster, c.weighted());
                            ctx.splats.splat(u, raster, c.value);
                            ctx.splats.splat(len, raster, c.weighted());
                        }
                    }
                },
            );
        })?;
        Some(Box::new(BdptPass {
            bdpt: self,
            walk,
            light_paths,
        }))
    }
}

impl CameraPhase for BdptPass<'_> {
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let light_path = self
            .light_paths
            .path(sample.pixel as usize % self.light_paths.count().max(1));
        let layers = &self.bdpt.layers;
        camera_strategies(
            tracer,
            sampler,
            &self.walk,
            sample.dir,
            light_path,
            None,
            |strategy, c| {
                if let Strategy::Connection { s, t } = strategy {
                    layers.add(out, s, t, &c);
                }
            },
        );
    }
}

//! The scene's ray queries as integrators make them: counted per thread (for statistics) and,
//! for the benchmark's replay, optionally recorded. Integrators call these, never the
//! acceleration structure directly: here every ray, camera, light or shadow, passes through
//! the holes of alpha-tested materials (`Scene::meets`), and a scene without them takes the
//! plain queries.

use crate::accel::Hit;
use crate::light::LightSample;
use crate::scene::Scene;
use glam::Vec3;

/// Ray and sample counts, kept per thread and summed after each band.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub closest: u64,
    pub shadow: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.closest + self.shadow
    }
}

/// One traced query, as recorded for the benchmark's replay of an integrator's own rays.
#[derive(Clone, Copy, Debug)]
pub struct LoggedRay {
    pub origin: Vec3,
    pub dir: Vec3,
    pub t_max: f32,
    pub skip: [u32; 2],
    pub shadow: bool,
}

/// The scene's ray queries, counted (and optionally recorded).
pub struct Tracer<'a> {
    pub scene: &'a Scene,
    pub counts: RayCounts,
    /// When set, every query is appended here (benchmarks only).
    pub log: Option<Vec<LoggedRay>>,
}

impl<'a> Tracer<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        Tracer {
            scene,
            counts: RayCounts::default(),
            log: None,
        }
    }

    #[inline(always)]
    pub fn intersect(&mut self, origin: Vec3, dir: Vec3, skip: u32) -> Option<Hit> {
        self.counts.closest += 1;
        if let Some(log) = &mut self.log {
            log.push(LoggedRay {
                origin,
                dir,
                t_max: f32::INFINITY,
                skip: [skip, skip],
                shadow: false,
            });
        }
        let scene = self.scene;
        // Each accepted candidate's shading data is prefetched: `SurfaceInteraction::from_hit`
        // reads it as soon as the query returns, and on a dense mesh it lies beyond the L2
        // cache (a 100-byte record a triangle: 8 MiB on `lamp-caustic`), where waiting for it
        // was 5.7% of `mis`'s time there. `mis` +1.4% on `lamp-caustic`, +7.3% on
        // `caustic-glass`, `bdpt` on SmallVCM's box +4.5% (README, "Splat buffers kept, film
        // sums vectorised, hit records prefetched").
        if scene.alpha_tested {
            let key = crate::scene::ray_key(origin, dir);
            let meets = |tri, b1, b2| {
                let meets = scene.meets(tri, b1, b2, key);
                if meets {
                    scene.prefetch_triangle(tri);
                }
                meets
            };
            scene
                .accel
                .intersect_where(origin, dir, f32::INFINITY, skip, &meets)
        } else {
            let prefetch = |tri| scene.prefetch_triangle(tri);
            scene
                .accel
                .intersect_hinting(origin, dir, f32::INFINITY, skip, &prefetch)
        }
    }

    /// True if the segment from `from` to `to` is blocked; the two triangles are skipped.
    #[inline(always)]
    pub fn occluded(&mut self, from: Vec3, to: Vec3, skip_from: u32, skip_to: u32) -> bool {
        self.occluded_short_of(from, to, skip_from, skip_to, 0.0)
    }

    /// True if the shadow ray of light sample `ls`, from `from` (on triangle `skip_from`), is
    /// blocked. It stops where it enters the emitter's [`crate::light::ClearBall`], inside
    /// which nothing can block it: the same answer, without walking the light's own subtree.
    #[inline(always)]
    pub fn light_occluded(&mut self, from: Vec3, skip_from: u32, ls: &LightSample) -> bool {
        self.occluded_short_of(from, ls.point, skip_from, ls.triangle, ls.clear_distance)
    }

    /// [`Tracer::occluded`] testing only the part of the segment more than `clear` from `to`
    /// (the same ray, a smaller t_max).
    #[inline(always)]
    fn occluded_short_of(
        &mut self,
        from: Vec3,
        to: Vec3,
        skip_from: u32,
        skip_to: u32,
        clear: f32,
    ) -> bool {
        self.counts.shadow += 1;
        // Parametric on the unnormalised direction: t = 1 is the end point (pbrt-v4's SpawnRayTo),
        // stopping short of it by the same few ulps that `offset_origin` keeps off a surface,
        // so an occluder a millimetre from a distant light still casts its shadow.
        let dir = to - from;
        let length = dir.length().max(1e-30);
        let margin = crate::accel::surface_offset(to) / length;
        let mut t_max = 1.0 - margin.min(0.5);
        if clear > 0.0 {
            t_max = t_max.min(1.0 - clear / length);
        }
        if let Some(log) = &mut self.log {
            log.push(LoggedRay {
                origin: from,
                dir,
                t_max,
                skip: [skip_from, skip_to],
                shadow: true,
            });
        }
        let scene = self.scene;
        if scene.alpha_tested {
            let key = crate::scene::ray_key(from, dir);
            let meets = |tri, b1, b2| scene.meets(tri, b1, b2, key);
            scene
                .accel
                .occluded_where(from, dir, t_max, [skip_from, skip_to], &meets)
        } else {
            scene.accel.occluded(from, dir, t_max, skip_from, skip_to)
        }
    }
}

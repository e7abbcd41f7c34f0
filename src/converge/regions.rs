//! Parts of an image by what the camera sees there: the pixels whose centre's camera ray first
//! lands on each material of a chosen set, so that the report can score every integrator on
//! each part of a scene by itself. `veach-mis` needs it: which single strategy wins depends on
//! the plate (BSDF sampling on the sharp ones, light sampling on the rough ones), so a figure
//! for the whole image hides exactly what the scene is there to show, and issue 10 asks by how
//! much MIS beats each strategy plate by plate.

use super::{Reference, RunResult};
use crate::accel::NO_TRIANGLE;
use crate::metrics;
use crate::scene::Scene;
use glam::Vec2;

/// The pixels of one material, seen first through their centres.
#[derive(Clone, Debug)]
pub struct Region {
    /// The material's name in the scene file.
    pub name: String,
    /// One entry per pixel, row by row: true where the camera sees the material first (a
    /// reference's own mask is applied later, by [`score`]).
    pub mask: Vec<bool>,
    /// Pixels in `mask`.
    pub pixels: usize,
}

/// The regions of the materials whose names start with `prefix`, in the order the scene lists
/// the materials, for a `width`×`height` image of the scene's camera; materials the camera
/// does not see are left out.
pub fn material_regions(scene: &Scene, width: u32, height: u32, prefix: &str) -> Vec<Region> {
    let size = Vec2::new(width as f32, height as f32);
    let rays = scene.camera.raster_to_rays(size);
    let first_material: Vec<Option<u32>> = (0..height)
        .flat_map(|y| (0..width).map(move |x| Vec2::new(x as f32 + 0.5, y as f32 + 0.5)))
        .map(|raster| {
            let hit = scene.accel.intersect(
                scene.camera.position,
                rays.direction(raster),
                f32::INFINITY,
                NO_TRIANGLE,
            )?;
            Some(scene.triangles[hit.triangle as usize].material)
        })
        .collect();
    scene
        .materials
        .iter()
        .enumerate()
        .filter(|(_, m)| m.name.starts_with(prefix))
        .filter_map(|(i, m)| {
            let mask: Vec<bool> = first_material
                .iter()
                .map(|&f| f == Some(i as u32))
                .collect();
            let pixels = mask.iter().filter(|&&k| k).count();
            (pixels > 0).then(|| Region {
                name: m.name.clone(),
                mask,
                pixels,
            })
        })
        .collect()
}

/// Every run's final relMSE on one region.
#[derive(Clone, Debug)]
pub struct RegionScores {
    pub region: String,
    pub pixels: usize,
    /// (run label, relMSE of its final image on the region), in the order of the runs.
    pub rel_mse: Vec<(String, f64)>,
}

impl RegionScores {
    pub fn of(&self, label: &str) -> Option<f64> {
        self.rel_mse
            .iter()
            .find(|(l, _)| l == label)
            .map(|&(_, e)| e)
    }
}

/// Scores each run's final image on each region, against `reference` (on the pixels both the
/// region and the reference's own mask keep).
pub fn score(
    regions: &[Region],
    runs: &[RunResult],
    reference: &Reference,
) -> Result<Vec<RegionScores>, String> {
    regions
        .iter()
        .map(|region| {
            let mask: Vec<bool> = match &reference.mask {
                Some(keep) => region
                    .mask
                    .iter()
                    .zip(keep)
                    .map(|(a, b)| *a && *b)
                    .collect(),
                None => region.mask.clone(),
            };
            let rel_mse = runs
                .iter()
                .map(|r| {
                    let m = metrics::compare_masked(&r.image, &reference.image, Some(&mask))?;
                    Ok((r.label.clone(), m.rel_mse))
                })
                .collect::<Result<Vec<_>, String>>()?;
            Ok(RegionScores {
                region: region.name.clone(),
                pixels: mask.iter().filter(|&&k| k).count(),
                rel_mse,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::builtin;

    /// veach-mis shows its four plates, each where the scene puts it: one above the other,
    /// in the order of the file (the sharpest plate at the top, farthest from the camera).
    #[test]
    fn veach_mis_has_four_plate_regions_stacked_in_the_image() {
        let scene = builtin::open("veach-mis").unwrap();
        let (w, h) = (64, 64);
        let regions = material_regions(&scene, w, h, "plate_");
        let names: Vec<&str> = regions.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "plate_alpha_0.005",
                "plate_alpha_0.02",
                "plate_alpha_0.05",
                "plate_alpha_0.1"
            ]
        );
        let mean_row = |r: &Region| {
            let rows: usize = (0..r.mask.len())
                .filter(|&i| r.mask[i])
                .map(|i| i / w as usize)
                .sum();
            rows as f64 / r.pixels as f64
        };
        for pair in regions.windows(2) {
            assert!(
                pair[0].pixels > 50,
                "{} has {} pixels",
                pair[0].name,
                pair[0].pixels
            );
            assert!(
                mean_row(&pair[0]) < mean_row(&pair[1]),
                "{} should lie above {}",
                pair[0].name,
                pair[1].name
            );
        }
        // No pixel is in two regions.
        for i in 0..(w * h) as usize {
            assert!(regions.iter().filter(|r| r.mask[i]).count() <= 1);
        }
    }
}

//! The issue-10 scenes (`veach-mis`, `door`, `lamp-caustic`, `glossy-corner`) against their
//! Mitsuba 3 references (tests/data/README.md: how each was made, its blend, mask and noise):
//! every registered integrator agrees with each scene's reference on block means within the
//! noise, except where its method cannot render a path by design, and there the test asserts
//! that the missing part is missing. And a bad asset (a scene that fails to load, a reference
//! or mask of the wrong size) fails here, not in a user's session.
//!
//! Renders are 64×64 (each pixel covers 4×4 reference pixels: with the box pixel filter of
//! `SCENES.md` a block mean of the render estimates the same integral as the reference's
//! block over the same area). Blocks are judged by their standard errors (`common::blocks`:
//! ours from the film's per-pixel variance, the reference's from its own pixel-to-pixel
//! noise), never by hand-tuned tolerances; each comparison also asserts its own power: the
//! blocks' mean relative difference must be able to see a 5% bias (4.5 standard errors
//! below 5%).

mod common;
use bidirlab::converge::BuiltinReference;
use bidirlab::film::Film;
use bidirlab::image_io::read_image;
use bidirlab::scene::builtin::BUILTIN_SCENES;
use common::blocks::{
    batch_blocks, blocks, compare, estimated_pixel_noise, film_blocks, BlockImage, Mask,
};
use common::*;
use std::sync::Arc;
use std::time::Instant;

/// `vpl`'s VPLs a pass in these tests: fewer than its default, for more passes (independent
/// VPL sets) in the same time.
const VPLS: &[(&str, &str)] = &[("vpls", "64")];
/// `photon`'s photons a pass in these tests: 16 per pixel, for estimates that are not dots at
/// the default radius.
const PHOTONS: &[(&str, &str)] = &[("photons", "65536")];
/// On veach-mis, direct light by light and BSDF samples (as `mis`), photons for the rest: the
/// density estimate of a light's reflection in a plate of roughness 0.005 to 0.1 is ruled by
/// the rare photons that arrive inside the lobe, far too heavy-tailed to judge at a test's
/// budget (that is why Jensen takes direct light from the lights).
const PHOTONS_NEE: &[(&str, &str)] = &[("photons", "65536"), ("direct", "nee")];
/// On the door, a radius of 2 mm: at the default (0.003 × the scene's radius, 1.6 cm) the
/// door slab's brightly lit edges leak onto the wall beside them, the disc search's real
/// artefact, which `door_photon_leaks_at_the_frame` measures.
const PHOTONS_SMALL: &[(&str, &str)] = &[("photons", "65536"), ("radius", "0.002")];

/// Render size; the references are 256×256.
const SIZE: u32 = 64;
const SCALE: u32 = 256 / SIZE;
/// The bias a comparison must be able to see in the blocks' mean relative difference (4.5 of
/// its standard errors below it), unless its run says otherwise.
const POWER: f64 = 0.05;

/// A scene's reference at the render's block size, on the pixels `mask` keeps.
struct Reference {
    blocks: BlockImage,
    /// The render-size mask (None: every pixel).
    mask: Mask,
}

/// The render pixels compared for `scene`: those its shipped mask keeps (a render pixel where
/// it keeps every reference pixel the render pixel covers), less the pixels whose camera rays
/// (through the pixel's corners and centre) see an emitter first. Directly seen lights are
/// exact in every integrator (tests/reference.rs checks them on the Cornell box), while their
/// pixels' coverage noise (veach-mis's smallest light is a one-pixel sphere of radiance
/// 1 945) would swamp the image mean that these tests judge the reflected light by.
fn compared_pixels(scene: &bidirlab::scene::Scene, name: &str) -> Vec<bool> {
    let shipped = BuiltinReference::find(name).expect("a shipped reference");
    let mask = shipped
        .at_size(SIZE, SIZE)
        .expect("reference decodes")
        .expect("64 divides 256")
        .mask;
    let rays = scene
        .camera
        .raster_to_rays(glam::Vec2::new(SIZE as f32, SIZE as f32));
    let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)];
    (0..SIZE * SIZE)
        .map(|i| {
            let (x, y) = ((i % SIZE) as f32, (i / SIZE) as f32);
            let sees_light = corners.iter().any(|&(dx, dy)| {
                let d = rays.direction(glam::Vec2::new(x + dx, y + dy));
                scene
                    .accel
                    .intersect(rays.origin, d, f32::INFINITY, u32::MAX)
                    .is_some_and(|h| scene.material_of(h.triangle).is_emissive())
            });
            mask.as_ref().is_none_or(|m| m[i as usize]) && !sees_light
        })
        .collect()
}

impl Reference {
    /// `file`'s block means for render blocks of `block` pixels (reference blocks of
    /// `block × SCALE`) over the reference pixels that the render's `compared` pixels cover.
    fn new(file: &str, compared: &[bool], block: u32) -> Self {
        let full_mask = (0..256 * 256)
            .map(|i| compared[((i / 256 / SCALE) * SIZE + (i % 256) / SCALE) as usize])
            .collect();
        let r = read_image(std::path::Path::new(file)).expect("reference");
        let noise = estimated_pixel_noise(&r, block * SCALE);
        Reference {
            blocks: blocks(&r, Some(&noise), block * SCALE, &Some(full_mask)),
            mask: Some(compared.to_vec()),
        }
    }
}

/// The seed of a render that names none.
fn default_seed() -> u64 {
    bidirlab::session::RenderSettings::new("mis", 1, 1).seed
}

/// Renders `name` with `params` at `spp` from `seed`, and checks that no sample was dropped and
/// no pixel is NaN, infinite or negative.
fn clean(
    scene: &Arc<bidirlab::scene::Scene>,
    name: &str,
    params: &[(&str, &str)],
    spp: u64,
    seed: u64,
) -> Arc<Film> {
    let t0 = Instant::now();
    let mut s = settings(name, SIZE, SIZE, spp, params);
    s.seed = seed;
    let (film, stats) = render(scene, s);
    println!(
        "{} {name} {params:?}: {spp} spp in {:.1} s",
        scene.name,
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(stats.dropped, 0, "{name} {params:?} dropped samples");
    for l in 0..film.layer_names().len() {
        assert_all_finite(&film.snapshot(l));
    }
    film
}

/// The mean relative difference of `ours` from `reference` per channel over the compared
/// blocks that are not dim (reference at least a tenth of the mean block: a relative error
/// there says little about the image), each block weighing the same, and its standard error.
/// Unlike the image mean (a ratio of sums), it is not ruled by the few bright, noisy pixels
/// (veach-mis's highlights of its smallest light on the sharp plates are one-pixel points of
/// radiance ~1 650), so a bias of the image shows in it however the light is spread. The
/// blocks are not weighted by their estimated precision: where the noise is heavy-tailed,
/// blocks that have not yet met their rare bright paths are both low and seemingly precise,
/// and such weights would turn that into a bias.
fn block_relative_bias(ours: &BlockImage, reference: &BlockImage) -> ([f64; 3], [f64; 3]) {
    let mut out = ([0.0f64; 3], [0.0f64; 3]);
    for c in 0..3 {
        let kept: Vec<usize> = (0..ours.mean.len()).filter(|&b| ours.kept[b] > 0).collect();
        let mean =
            kept.iter().map(|&b| reference.mean[b][c]).sum::<f64>() / kept.len().max(1) as f64;
        let (mut sum, mut var, mut n) = (0.0f64, 0.0f64, 0usize);
        for &b in &kept {
            let r = reference.mean[b][c];
            if r.is_nan() || r <= 0.1 * mean {
                continue;
            }
            sum += ours.mean[b][c] / r - 1.0;
            // Var(a/r − 1) ≈ (var_a + var_r) / r² for independent estimates near each other.
            var += (ours.var[b][c] + reference.var[b][c]) / (r * r);
            n += 1;
        }
        let n = n.max(1) as f64;
        out.0[c] = sum / n;
        out.1[c] = var.sqrt() / n;
    }
    out
}

/// Asserts that `film` agrees with `reference`: no block-channel beyond `max_z` standard
/// errors (for 192 block-channels of 8×8 pixels, 5.5 leaves Gaussian noise a chance of about
/// 10⁻⁵ to fail and heavier-tailed Monte Carlo block means some room), each channel's image
/// mean within 4.5 of its standard errors, the blocks' mean relative difference
/// ([`block_relative_bias`]) within 4.5 of its standard errors, and those small enough to see a
/// `power` bias.
fn assert_agrees(label: &str, ours: &Ours, reference: &Reference, max_z: f64, power: f64) {
    let (each, ours) = (&ours.each, &ours.blocks);
    let c = compare(ours, &reference.blocks, 0.01);
    let (mut bias, mut se) = block_relative_bias(ours, &reference.blocks);
    if each.len() > 1 {
        // Blocks err together across the image too (one pass's VPLs or photons light all of
        // them): the blocks' mean relative difference and its error come from the renders'
        // spread, with the reference's own noise (the first term with ours exact) added.
        let exact_ours = BlockImage {
            var: vec![[0.0; 3]; ours.var.len()],
            ..ours.clone()
        };
        let (_, reference_se) = block_relative_bias(&exact_ours, &reference.blocks);
        let biases: Vec<[f64; 3]> = each
            .iter()
            .map(|e| block_relative_bias(e, &reference.blocks).0)
            .collect();
        let n = biases.len() as f64;
        for ch in 0..3 {
            let m = biases.iter().map(|b| b[ch]).sum::<f64>() / n;
            let spread = biases.iter().map(|b| (b[ch] - m).powi(2)).sum::<f64>() / (n - 1.0);
            bias[ch] = m;
            se[ch] = (spread / n + reference_se[ch].powi(2)).sqrt();
        }
    }
    let (bx, by, ch) = c.worst_block;
    let b = (by * ours.blocks_x + bx) as usize;
    println!(
        "{label}: worst block z {:.2} at {:?} (ours {:.5} ± {:.5}, reference {:.5} ± {:.5}), block bias \
         {:+.2}% {:+.2}% {:+.2}% (se up to {:.2}%), image mean {:+.2}% {:+.2}% {:+.2}% (se {:.2}%), {} block-channels",
        c.worst_z,
        c.worst_block,
        ours.mean[b][ch],
        ours.var[b][ch].sqrt(),
        reference.blocks.mean[b][ch],
        reference.blocks.var[b][ch].sqrt(),
        100.0 * bias[0],
        100.0 * bias[1],
        100.0 * bias[2],
        100.0 * se.iter().cloned().fold(0.0, f64::max),
        100.0 * c.relative_bias[0],
        100.0 * c.relative_bias[1],
        100.0 * c.relative_bias[2],
        100.0 * c.bias_se[1],
        c.compared,
    );
    assert!(c.compared > 0, "{label}: nothing compared");
    assert!(
        c.worst_z < max_z,
        "{label}: block {:?} is {:.2} standard errors off",
        c.worst_block,
        c.worst_z
    );
    for ch in 0..3 {
        assert!(
            c.relative_bias[ch].abs() < 4.5 * c.bias_se[ch] + 1e-4,
            "{label}: channel {ch} image mean off by {:.3}% (se {:.3}%)",
            100.0 * c.relative_bias[ch],
            100.0 * c.bias_se[ch]
        );
        assert!(
            bias[ch].abs() < 4.5 * se[ch],
            "{label}: channel {ch} mean block bias {:.3}% (se {:.3}%)",
            100.0 * bias[ch],
            100.0 * se[ch]
        );
        assert!(
            4.5 * se[ch] < power,
            "{label}: channel {ch} too noisy to see a {:.0}% bias (se {:.3}%)",
            100.0 * power,
            100.0 * se[ch]
        );
    }
}

/// How the tests run one integrator on a scene: its spp, block size, and the bias it must be
/// able to see.
struct Run {
    name: &'static str,
    spp: u64,
    block: u32,
    power: f64,
    /// Independent renders (seeds) the spp are split into, whose spread gives the blocks'
    /// errors; 1: one render, its pixels' own variances.
    renders: u32,
    params: &'static [(&'static str, &'static str)],
}

const fn run(name: &'static str, spp: u64, block: u32) -> Run {
    Run {
        name,
        spp,
        block,
        power: POWER,
        renders: 1,
        params: &[],
    }
}

/// A method whose pixels share a pass's light-path products (its VPLs, its photon map): the
/// pixels of a block err together, so the blocks' errors come from the spread of `renders`
/// independent renders ([`batch_blocks`]), not from the pixels' variances.
const fn shared_run(
    name: &'static str,
    spp: u64,
    block: u32,
    renders: u32,
    params: &'static [(&'static str, &'static str)],
    power: f64,
) -> Run {
    Run {
        name,
        spp,
        block,
        power,
        renders,
        params,
    }
}

/// A run's block means with their errors, and (from several renders) each render's own.
struct Ours {
    blocks: BlockImage,
    each: Vec<BlockImage>,
}

/// The block means of a run's renders at `block` pixels, with their errors.
fn ours_blocks(films: &[Arc<Film>], block: u32, mask: &Mask) -> Ours {
    match films {
        [film] => Ours {
            blocks: film_blocks(film, block, mask),
            each: vec![],
        },
        _ => {
            let each: Vec<BlockImage> = films
                .iter()
                .map(|f| blocks(&f.snapshot(0), None, block, mask))
                .collect();
            Ours {
                blocks: batch_blocks(&each),
                each,
            }
        }
    }
}

/// A run that by the scene's design converges so slowly that at a test's budget it sees only
/// a `power` bias (each use says why).
const fn weak_run(name: &'static str, spp: u64, block: u32, power: f64) -> Run {
    Run {
        name,
        spp,
        block,
        power,
        renders: 1,
        params: &[],
    }
}

/// Runs every registered integrator on `scene_name` as `table` says (a new integrator fails
/// here until it is given its line) against `file`, but those for which `special` takes over
/// (returns true).
fn every_integrator(
    scene_name: &str,
    file: &str,
    table: &[Run],
    max_z: f64,
    mut special: impl FnMut(&str, &[Arc<Film>], &[bool]) -> bool,
) {
    let scene = builtin(scene_name);
    let compared = compared_pixels(&scene, scene_name);
    for info in bidirlab::integrators::registry() {
        // BIDIRLAB_TEST_ONLY=vpl,photon runs only those (while tuning a new integrator's line).
        let only = std::env::var("BIDIRLAB_TEST_ONLY");
        if only.is_ok_and(|o| !o.split(',').any(|n| n == info.name)) {
            continue;
        }
        let r = table
            .iter()
            .find(|r| r.name == info.name)
            .unwrap_or_else(|| panic!("{scene_name}: no line for integrator {}", info.name));
        let films: Vec<Arc<Film>> = (0..r.renders as u64)
            .map(|k| {
                let spp = r.spp / r.renders as u64;
                clean(&scene, info.name, r.params, spp, default_seed() + k)
            })
            .collect();
        if !special(info.name, &films, &compared) {
            let reference = Reference::new(file, &compared, r.block);
            let label = format!("{scene_name} {}", info.name);
            let ours = ours_blocks(&films, r.block, &reference.mask);
            assert_agrees(&label, &ours, &reference, max_z, r.power);
        }
    }
}

/// Veach's MIS plates: area lights only, no delta surface, so every integrator renders every
/// pixel. Each single strategy is heavy-tailed on the plates where it loses by design (the
/// scene's purpose: BSDF sampling rarely hits a small light through a rough plate, light
/// sampling rarely lands in a sharp plate's lobe): `naive` and `nee` are judged on 16×16-pixel
/// blocks (four times the samples per block of the others' 8×8), enough for their rare bright
/// paths to be in the sample variance, and at this budget see a 12% and a 25% bias (measured
/// standard errors of the blocks' mean 2.1% and 5.0%; 5% would take them minutes). Light
/// tracing's sharp-plate highlights are heavy-tailed too: 10% at 1 024 spp. `vpl` and
/// `photon` (direct light by NEE and MIS, see `PHOTONS_NEE`) are judged on the spread of 16
/// renders each: they see 6% and 10% (standard errors 1.1% and 1.8%).
#[test]
fn veach_mis_every_integrator_agrees() {
    let table = [
        weak_run("naive", 2048, 16, 0.12),
        weak_run("nee", 4096, 16, 0.25),
        run("mis", 512, 8),
        weak_run("light", 1024, 8, 0.1),
        run("bdpt", 512, 8),
        run("vcm", 512, 8),
        shared_run("vpl", 1024, 16, 16, VPLS, 0.06),
        shared_run("photon", 512, 16, 16, PHOTONS_NEE, 0.1),
    ];
    every_integrator(
        "veach-mis",
        "tests/data/veach-mis.exr",
        &table,
        5.5,
        |_, _, _| false,
    );
}

/// GGX and Lambertian corners next to the light: no delta surface, every integrator renders
/// every pixel. `nee` meets the same heavy tail as on veach-mis (light sampling on the silver
/// box's α = 0.02 lobe): 16×16-pixel blocks; light tracing sees an 8% bias at 128 spp.
#[test]
fn glossy_corner_every_integrator_agrees() {
    let table = [
        run("naive", 1024, 8),
        run("nee", 1024, 16),
        run("mis", 256, 8),
        weak_run("light", 128, 8, 0.08),
        run("bdpt", 64, 8),
        run("vcm", 64, 8),
        shared_run("vpl", 256, 16, 16, VPLS, 0.06),
        shared_run("photon", 256, 16, 16, PHOTONS, POWER),
    ];
    every_integrator(
        "glossy-corner",
        "tests/data/glossy-corner.exr",
        &table,
        5.5,
        |_, _, _| false,
    );
}

/// The door ajar: all light comes through a 9 cm gap after diffuse bounces. Camera paths find
/// it by chance, so their noise is heavy-tailed: 16×16-pixel blocks (48 block-channels) with
/// enough samples each that the sample variance has seen the rare paths (`naive`, which must
/// also hit the light after them, sees a 6% bias at 6 144 spp: standard error 1.1%); light
/// paths cross the gap easily. Few of `vpl`'s VPLs land in the dark room (64 light paths a
/// pass here), so at 256 spp it can only see a 17% bias (measured standard error 3.7%).
#[test]
fn door_every_integrator_agrees() {
    let table = [
        weak_run("naive", 6144, 16, 0.06),
        run("nee", 1024, 16),
        run("mis", 1024, 16),
        run("light", 512, 16),
        run("bdpt", 128, 16),
        run("vcm", 128, 16),
        shared_run("vpl", 256, 16, 16, VPLS, 0.17),
        shared_run("photon", 512, 16, 16, PHOTONS_SMALL, 0.2),
    ];
    every_integrator("door", "tests/data/door.exr", &table, 5.0, |_, _, _| false);
}

/// Photon mapping's disc search at the default radius (0.003 × the scene's bounding radius,
/// about 1 cm here) takes photons from every surface within reach: beside the door slab's
/// edges, which the lit room lights directly, the wall and the slab's faces gather the edges'
/// photons as if they had landed on them. The frame glows (measured +11% on the image's block
/// means at 64×64), and at a 2 mm radius the glow is gone (the run above agrees).
#[test]
fn door_photon_leaks_at_the_frame() {
    let scene = builtin("door");
    let compared = compared_pixels(&scene, "door");
    let reference = Reference::new("tests/data/door.exr", &compared, 16);
    let films: Vec<Arc<Film>> = (0..8)
        .map(|k| clean(&scene, "photon", PHOTONS, 16, default_seed() + k))
        .collect();
    let ours = ours_blocks(&films, 16, &reference.mask);
    let each: Vec<f64> = ours
        .each
        .iter()
        .map(|e| block_relative_bias(e, &reference.blocks).0[1])
        .collect();
    let n = each.len() as f64;
    let bias = each.iter().sum::<f64>() / n;
    let se = (each.iter().map(|b| (b - bias).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    println!(
        "door photon at the default radius: block bias {:+.2}% (se {:.2}%)",
        100.0 * bias,
        100.0 * se
    );
    assert!(
        bias > 0.04 && bias > 4.5 * se,
        "the frame's leak: {bias} (se {se})"
    );
}

/// The lamp: a point light over a table with a glass sphere and a mirror ring. On the
/// mask's pixels (not seeing glass or mirror first: there the reference itself lacks the
/// specular–diffuse–specular caustics) the light-path methods agree with the full reference.
/// The camera-path methods cannot render the point light's caustics on the table: no camera
/// path hits a delta light, and a shadow ray cannot follow a refraction or a mirror
/// reflection. So `nee` and `mis` agree with `lamp-caustic-path.exr` (Mitsuba's path tracer,
/// the same limit) and are far below the full reference where the caustics fall; `naive`,
/// which only finds light by hitting an emitter, renders nothing at all. `vpl` misses the
/// caustics too (its direct light is NEE's) and is held to that alone (see below). `photon`
/// renders everything, the caustics seen through the glass included. BDPT's and VCM's
/// connections into the glass sphere's focus are heavy-tailed in red (the table's colour):
/// they see a 7% bias at 256 spp (standard error 1.2%).
#[test]
fn lamp_caustic_light_paths_render_the_caustics_and_camera_paths_miss_them() {
    const FULL: &str = "tests/data/lamp-caustic.exr";
    const PATH: &str = "tests/data/lamp-caustic-path.exr";
    let table = [
        run("naive", 16, 8),
        run("nee", 1024, 8),
        run("mis", 1024, 8),
        run("light", 1024, 8),
        weak_run("bdpt", 256, 8, 0.07),
        weak_run("vcm", 256, 8, 0.07),
        shared_run("vpl", 256, 16, 16, VPLS, POWER),
        shared_run("photon", 256, 16, 16, PHOTONS, POWER),
    ];
    let mut camera_paths = 0;
    every_integrator(
        "lamp-caustic",
        FULL,
        &table,
        5.5,
        |name, films, compared| {
            match name {
                "naive" => {
                    // Every light is a delta light: nothing for BSDF sampling to hit.
                    let img = films[0].snapshot(0);
                    assert!(
                        img.pixels.iter().all(|p| *p == glam::Vec3::ZERO),
                        "naive renders a point light's scene black"
                    );
                    true
                }
                "nee" | "mis" | "vpl" => {
                    camera_paths += 1;
                    let (full, path_only) = (
                        Reference::new(FULL, compared, 8),
                        Reference::new(PATH, compared, 8),
                    );
                    let label = format!("lamp-caustic {name} (camera paths only)");
                    let ours = ours_blocks(films, 8, &path_only.mask);
                    // `vpl` renders a different set of paths from the path tracer's: its
                    // direct light is next event estimation's, which cannot see the caustic
                    // (L S D E), and its connections to VPLs cannot pass the glass or the ring
                    // (it lacks L D S D E, which BSDF sampling finds: 1% of the image), while a
                    // VPL left on the table by light through the glass lights other points
                    // (L S D D E, which the path tracer lacks). So it is held only to what it
                    // must miss, the caustics, below.
                    if name != "vpl" {
                        assert_agrees(&label, &ours, &path_only, 5.5, POWER);
                    }
                    // The caustic blocks: where the full reference exceeds the camera-path one by
                    // more than 10% and by 10 standard errors (the two references' and this
                    // render's together: blocks where this render can tell them apart). There the
                    // render must be below the full reference by 5 standard errors.
                    let ours = ours_blocks(films, 8, &full.mask).blocks;
                    let mut caustic = 0;
                    for b in 0..ours.mean.len() {
                        for c in 0..3 {
                            let (f, p) = (full.blocks.mean[b][c], path_only.blocks.mean[b][c]);
                            let sd_all = (full.blocks.var[b][c]
                                + path_only.blocks.var[b][c]
                                + ours.var[b][c])
                                .sqrt();
                            if ours.kept[b] == 0 || !(f - p > 0.1 * f && f - p > 10.0 * sd_all) {
                                continue;
                            }
                            caustic += 1;
                            let o = ours.mean[b][c];
                            let sd = (ours.var[b][c] + full.blocks.var[b][c]).sqrt();
                            assert!(
                            f - o > 5.0 * sd,
                            "{name}: caustic block {b} channel {c}: {o} is not significantly below {f} (sd {sd})"
                        );
                        }
                    }
                    println!(
                        "{label}: below the full reference in all {caustic} caustic block-channels"
                    );
                    assert!(caustic >= 6, "the references show the caustics ({caustic})");
                    true
                }
                _ => false,
            }
        },
    );
    assert_eq!(camera_paths, 3);
}

/// Every scene file in assets/ loads, is a built-in scene with its purpose, and has a shipped
/// reference (and mask) of the scene's own size: a broken asset fails here.
#[test]
fn every_asset_loads_and_its_reference_fits() {
    let mut files: Vec<_> = std::fs::read_dir("assets")
        .expect("assets/")
        .map(|e| e.expect("assets/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "gltf" || e == "glb"))
        .collect();
    files.sort();
    assert_eq!(files.len(), BUILTIN_SCENES.len(), "{files:?}");
    for path in files {
        let scene = bidirlab::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let builtin = BUILTIN_SCENES
            .iter()
            .find(|b| b.name == name)
            .unwrap_or_else(|| panic!("{}: not in the built-in table", path.display()));
        assert_eq!(scene.purpose.as_deref(), Some(builtin.description));
        let r =
            BuiltinReference::find(&name).unwrap_or_else(|| panic!("{name}: no shipped reference"));
        let img = r.image().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (img.width, img.height),
            scene.default_resolution(),
            "{}: reference size",
            r.file
        );
        if let Some(m) = r.mask().unwrap_or_else(|e| panic!("{e}")) {
            assert_eq!(m.len(), img.pixels.len());
            assert!(m.iter().any(|&k| k) && m.iter().any(|&k| !k));
        }
    }
    let path_only = read_image(std::path::Path::new("tests/data/lamp-caustic-path.exr")).unwrap();
    assert_eq!((path_only.width, path_only.height), (256, 256));
}

/// Issue 10's point of veach-mis, plate by plate: MIS beats both strategies it combines, BSDF
/// sampling alone (`naive`) and light sampling alone (`nee`), on every plate, each single
/// strategy losing by far on the plates where it is weak. Judged at equal samples per pixel (a
/// sample of each costs about the same: `docs/tradeoffs.md`, whose part-by-part table gives
/// the equal-time factors, 2.6× to 5 000× in its last run) by relMSE against the reference on
/// the pixels where the camera sees each plate (`converge::regions`, as the report scores).
/// The factors asked for are well inside the measured ones: at this budget, over four seeds,
/// nee/mis was 2.3–2.9× on the roughest plate and 160–1 500× on the sharpest, naive/mis
/// 3.9–3 100× on the sharpest and 450–1 900× on the roughest.
#[test]
fn veach_mis_mis_beats_both_single_strategies_on_every_plate() {
    use bidirlab::converge::regions::material_regions;
    use bidirlab::metrics::compare_masked;
    let scene = builtin("veach-mis");
    let reference = BuiltinReference::find("veach-mis")
        .expect("a shipped reference")
        .at_size(SIZE, SIZE)
        .expect("the reference reads")
        .expect("256 is a multiple of the render size");
    let plates = material_regions(&scene, SIZE, SIZE, "plate_");
    assert_eq!(plates.len(), 4, "veach-mis has four plates in view");
    let errors = |integrator: &str| -> Vec<f64> {
        let (film, _) = render(&scene, settings(integrator, SIZE, SIZE, 256, &[]));
        let image = film.snapshot(0);
        assert_all_finite(&image);
        plates
            .iter()
            .map(|p| {
                compare_masked(&image, &reference.image, Some(&p.mask))
                    .expect("same size")
                    .rel_mse
            })
            .collect()
    };
    let (mis, nee, naive) = (errors("mis"), errors("nee"), errors("naive"));
    for (k, p) in plates.iter().enumerate() {
        eprintln!(
            "{}: relMSE mis {:.3e}, nee {:.3e} ({:.1}×), naive {:.3e} ({:.1}×)",
            p.name,
            mis[k],
            nee[k],
            nee[k] / mis[k],
            naive[k],
            naive[k] / mis[k]
        );
        assert!(
            nee[k] > 1.25 * mis[k] && naive[k] > 1.25 * mis[k],
            "{}: mis must beat both single strategies: relMSE mis {:.3e}, nee {:.3e}, naive {:.3e}",
            p.name,
            mis[k],
            nee[k],
            naive[k]
        );
    }
    // Each single strategy loses by an order of magnitude where the scene says it should: light
    // sampling on the sharpest plate (a narrow lobe a light sample rarely falls in), BSDF
    // sampling on the roughest (small lights a wide lobe rarely hits).
    assert!(nee[0] > 10.0 * mis[0], "nee on the sharpest plate");
    assert!(naive[3] > 10.0 * mis[3], "naive on the roughest plate");
}

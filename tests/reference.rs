//! Agreement with the Mitsuba 3 references (tests/data/*.exr, copies of
//! ../shared/reference/*.exr; see tests/data/README.md): block means, each against its own
//! standard error — ours from the film's per-pixel variance, the reference's from its own
//! pixel-to-pixel noise (`common::blocks`) — and the image mean per channel against its
//! standard error, never tolerances tuned by hand.

mod common;
use bidirlab::image_io::read_image;
use common::blocks::{blocks, compare, estimated_pixel_noise, film_blocks, BlockImage};
use common::*;

/// A reference image's block means and their noise, for blocks of `block` pixels.
fn reference_blocks(file: &str, block: u32) -> BlockImage {
    let r = read_image(std::path::Path::new(file)).expect("reference");
    let noise = estimated_pixel_noise(&r, block);
    blocks(&r, Some(&noise), block, &None)
}

/// Asserts the comparison: no block-channel beyond `max_z` standard deviations (chosen for
/// the number of block-channels judged and the heavier-than-Gaussian tails of Monte Carlo
/// block means), and each channel's image mean within 4.5 of its standard errors.
fn assert_agrees(label: &str, c: &common::blocks::Comparison, max_z: f64) {
    println!(
        "{label}: worst block z {:.2} at {:?}, image mean {:+.3}% {:+.3}% {:+.3}% (se {:.3}%), {} block-channels, {} skipped",
        c.worst_z,
        c.worst_block,
        100.0 * c.relative_bias[0],
        100.0 * c.relative_bias[1],
        100.0 * c.relative_bias[2],
        100.0 * c.bias_se[1],
        c.compared,
        c.skipped
    );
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
    }
}

/// The Cornell box (Mitsuba `path`, unlimited depth, 9216 spp) on 16×16 blocks: 768
/// block-channels, judged at 5.5 standard deviations.
#[test]
fn forward_integrators_match_mitsuba_on_the_cornell_box() {
    let scene = builtin("cornell-box");
    let reference = reference_blocks("tests/data/cornell-box.exr", 16);
    for (name, params) in all_configurations() {
        // BSDF sampling alone finds the small light only by chance: it needs more samples for
        // the same noise.
        let spp = if bsdf_only(name, &params) { 192 } else { 48 };
        let (film, stats) = render(&scene, settings(name, 256, 256, spp, &params));
        assert_eq!(stats.dropped, 0);
        assert_all_finite(&film.snapshot(0));
        let c = compare(&film_blocks(&film, 16, &None), &reference, 0.01);
        assert_agrees(&format!("{name} {params:?}"), &c, 5.5);
    }
}

/// The strategies' layers of `mis`: unweighted, each is exactly what the single-strategy
/// integrator computes with the same sample streams (BSDF alone = `naive`, light alone =
/// `nee`), so each converges to the image on its own; weighted, they add up to the image.
#[test]
fn mis_layers_are_the_single_strategy_images() {
    let scene = builtin("cornell-box");
    let (film, _) = render(&scene, settings("mis", 48, 48, 8, &[]));
    let names = film.layer_names().to_vec();
    let layer = |n: &str| film.snapshot(names.iter().position(|l| l == n).unwrap());
    for (name, twin) in [("unweighted/bsdf", "naive"), ("unweighted/light", "nee")] {
        let a = layer(name);
        let b = render(&scene, settings(twin, 48, 48, 8, &[])).0.snapshot(0);
        for (x, y) in a.pixels.iter().zip(&b.pixels) {
            assert!(
                (*x - *y).abs().max_element() <= 1e-4 * (1.0 + y.max_element()),
                "{name} vs {twin}: {x} {y}"
            );
        }
    }
    let (img, wb, wl) = (
        film.snapshot(0),
        layer("weighted/bsdf"),
        layer("weighted/light"),
    );
    for i in 0..img.pixels.len() {
        let sum = wb.pixels[i] + wl.pixels[i];
        assert!(
            (sum - img.pixels[i]).abs().max_element() <= 1e-5 * (1.0 + img.pixels[i].max_element())
        );
    }
}

/// The caustic scene (glass and mirror spheres under a small light; Mitsuba `path` where the
/// camera first meets glass or mirror, its light tracer elsewhere) checks the dielectric and
/// mirror models in a room. Forward paths find its caustics only by BSDF sampling, so their
/// noise is heavy-tailed: at a few thousand spp the sample variance still misses light not
/// sampled yet (at 2048 spp the worst block sat 5.6 of its standard errors low). At 8192 spp
/// on a 64×64 image (each pixel covers 4×4 reference pixels) the 8×8-pixel blocks' errors are
/// Gaussian enough to judge at 5.5 standard deviations: the correct scene's worst block was
/// measured at 3.9, a mirror of reflectance 0.81 instead of 0.9 at 13.4, glass of ior 1.33
/// instead of 1.5 at 12.6.
#[test]
fn glass_and_mirror_match_mitsuba_on_the_caustic_scene() {
    let scene = builtin("caustic-glass");
    let reference = reference_blocks("tests/data/caustic-glass.exr", 32);
    let (film, stats) = render(&scene, settings("mis", 64, 64, 8192, &[]));
    assert_eq!(stats.dropped, 0);
    assert_all_finite(&film.snapshot(0));
    let c = compare(&film_blocks(&film, 8, &None), &reference, 0.01);
    assert_agrees("caustic-glass mis", &c, 5.5);
}

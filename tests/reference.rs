//! Agreement with the Mitsuba 3 reference of the Cornell box (tests/data/cornell-box.exr, a
//! copy of ../shared/reference/cornell-box.exr: Mitsuba `path`, unlimited depth, 9216 spp).
//! Bias is judged on 16×16 block means, each against its own standard error (ours from the
//! film's per-pixel variance, the reference's ≈ 0.06% as its README states), not per pixel.

mod common;
use bidirlab::film::LayerImage;
use bidirlab::image_io::read_image;
use common::*;

const BLOCK: u32 = 16;

struct BlockStats {
    worst_z: f64,
    worst_block: (u32, u32, usize),
    mean_relative_bias: f64,
}

fn block_means(img: &LayerImage) -> Vec<[f64; 3]> {
    let (bw, bh) = (img.width / BLOCK, img.height / BLOCK);
    let mut out = vec![[0.0; 3]; (bw * bh) as usize];
    for y in 0..img.height {
        for x in 0..img.width {
            let b = ((y / BLOCK) * bw + x / BLOCK) as usize;
            for (c, o) in out[b].iter_mut().enumerate() {
                *o += img.get(x, y)[c] as f64 / (BLOCK * BLOCK) as f64;
            }
        }
    }
    out
}

fn compare_blocks(
    ours: &LayerImage,
    var_of_mean: &LayerImage,
    reference: &LayerImage,
) -> BlockStats {
    let (a, v, r) = (
        block_means(ours),
        block_means(var_of_mean),
        block_means(reference),
    );
    let bw = ours.width / BLOCK;
    let (mut worst_z, mut worst_block) = (0.0f64, (0, 0, 0));
    let (mut sum_ours, mut sum_ref) = (0.0, 0.0);
    for b in 0..a.len() {
        for c in 0..3 {
            // var(block mean) = Σ var(pixel mean) / n²; block_means already divided once by n.
            let var_ours = v[b][c] / (BLOCK * BLOCK) as f64;
            let var_ref = (6e-4 * r[b][c]).powi(2);
            let sd = (var_ours + var_ref).sqrt();
            sum_ours += a[b][c];
            sum_ref += r[b][c];
            if sd < 1e-9 {
                assert!(
                    (a[b][c] - r[b][c]).abs() < 1e-6,
                    "block {b} differs where both are black"
                );
                continue;
            }
            let z = (a[b][c] - r[b][c]).abs() / sd;
            if z > worst_z {
                worst_z = z;
                worst_block = (b as u32 % bw, b as u32 / bw, c);
            }
        }
    }
    BlockStats {
        worst_z,
        worst_block,
        mean_relative_bias: sum_ours / sum_ref - 1.0,
    }
}

#[test]
fn forward_integrators_match_mitsuba_on_the_cornell_box() {
    let scene = builtin("cornell-box");
    let reference =
        read_image(std::path::Path::new("tests/data/cornell-box.exr")).expect("reference");
    assert_eq!((reference.width, reference.height), (256, 256));
    for (name, params) in all_configurations() {
        // Naive finds the small light only by chance: it needs more samples for the same noise.
        let spp = if name == "naive" { 192 } else { 48 };
        let (film, stats) = render(&scene, settings(name, 256, 256, spp, &params));
        assert_eq!(stats.dropped, 0);
        let img = film.snapshot(0);
        assert_all_finite(&img);
        let s = compare_blocks(&img, &film.variance_of_mean(), &reference);
        let label = format!("{name} {params:?}");
        println!(
            "{label}: worst block z {:.2} at {:?}, whole-image bias {:+.3}%",
            s.worst_z,
            s.worst_block,
            100.0 * s.mean_relative_bias
        );
        // 768 block-channel tests: 5.5 standard deviations leaves room for their count and
        // for the heavier-than-Gaussian tails of a few dozen samples.
        assert!(
            s.worst_z < 5.5,
            "{label}: block {:?} is {:.2} standard errors off",
            s.worst_block,
            s.worst_z
        );
        assert!(
            s.mean_relative_bias.abs() < 0.005,
            "{label}: image mean off by {:.3}%",
            100.0 * s.mean_relative_bias
        );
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

/// The caustic scene (glass and mirror spheres; Mitsuba reference by path + light tracing)
/// checks the dielectric and mirror models. Forward paths find the caustics (on the floor
/// through the glass, on the ceiling from the mirror) only by BSDF sampling, so their noise is
/// heavy-tailed: at a few dozen spp a 16×16 block is typically 10–20% low, with the missing
/// energy arriving later as fireflies, and the sample variance cannot see what has not been
/// sampled yet. So this test renders at 64×64 with 1024 spp (each pixel then covers 4×4
/// reference pixels) and judges 16 coarse blocks and the image mean. At 2048 spp the blocks
/// were measured within ±4% and the image mean within 0.03%.
#[test]
fn glass_and_mirror_match_mitsuba_on_the_caustic_scene() {
    let scene = builtin("caustic-glass");
    let reference =
        read_image(std::path::Path::new("tests/data/caustic-glass.exr")).expect("reference");
    let (film, stats) = render(&scene, settings("mis", 64, 64, 1024, &[]));
    assert_eq!(stats.dropped, 0);
    let img = film.snapshot(0);
    assert_all_finite(&img);
    let coarse = |im: &LayerImage| {
        let mut out = [[0.0f64; 3]; 16];
        let n = im.width / 4;
        for y in 0..im.height {
            for x in 0..im.width {
                let b = ((y / n) * 4 + x / n) as usize;
                for (c, o) in out[b].iter_mut().enumerate() {
                    *o += im.get(x, y)[c] as f64 / (n * n) as f64;
                }
            }
        }
        out
    };
    let (a, r) = (coarse(&img), coarse(&reference));
    let mut worst = 0.0f64;
    for b in 0..16 {
        for c in 0..3 {
            worst = worst.max((a[b][c] / r[b][c] - 1.0).abs());
        }
    }
    let (ma, mr) = (img.mean(), reference.mean());
    let bias = ((ma - mr) / mr).abs().max_element();
    println!(
        "caustic-glass mis: worst coarse block {:+.2}%, image mean {:+.3}%",
        100.0 * worst,
        100.0 * bias
    );
    assert!(worst < 0.08, "a coarse block is {:.1}% off", 100.0 * worst);
    assert!(bias < 0.01, "image mean off by {:.3}%", 100.0 * bias);
}

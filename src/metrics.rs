//! Image error figures of `SCENES.md`, over all pixels and channels:
//! RMSE; relMSE = mean((x − ref)² / (ref² + 0.01)); and MAPE, the mean absolute percentage
//! error over the values where ref > 0. With a mask, "all pixels" are the pixels it keeps: a
//! reference's mask leaves out what its own method could not render (see tests/data/README.md).

use crate::film::LayerImage;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorMetrics {
    pub rmse: f64,
    pub rel_mse: f64,
    /// In percent.
    pub mape: f64,
}

/// Compares `image` to `reference`; they must have the same size.
pub fn compare(image: &LayerImage, reference: &LayerImage) -> Result<ErrorMetrics, String> {
    compare_masked(image, reference, None)
}

/// [`compare`] over the pixels `mask` keeps (true = compared; one entry per pixel, row by row).
pub fn compare_masked(
    image: &LayerImage,
    reference: &LayerImage,
    mask: Option<&[bool]>,
) -> Result<ErrorMetrics, String> {
    if image.width != reference.width || image.height != reference.height {
        return Err(format!(
            "sizes differ: {}×{} against a {}×{} reference",
            image.width, image.height, reference.width, reference.height
        ));
    }
    if let Some(m) = mask {
        if m.len() != reference.pixels.len() {
            return Err(format!(
                "the mask has {} pixels, the {}×{} reference {}",
                m.len(),
                reference.width,
                reference.height,
                reference.pixels.len()
            ));
        }
    }
    let (mut se, mut rel, mut ape, mut n_ape, mut kept) = (0.0f64, 0.0f64, 0.0f64, 0u64, 0usize);
    for (i, (x, r)) in image.pixels.iter().zip(&reference.pixels).enumerate() {
        if mask.is_some_and(|m| !m[i]) {
            continue;
        }
        kept += 1;
        for c in 0..3 {
            let (x, r) = (x[c] as f64, r[c] as f64);
            let d = x - r;
            se += d * d;
            rel += d * d / (r * r + 0.01);
            if r > 0.0 {
                ape += (d / r).abs();
                n_ape += 1;
            }
        }
    }
    let n = (kept * 3).max(1) as f64;
    Ok(ErrorMetrics {
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        mape: if n_ape > 0 {
            100.0 * ape / n_ape as f64
        } else {
            0.0
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Color;

    #[test]
    fn known_values() {
        let mut a = LayerImage::new(2, 1);
        let mut r = LayerImage::new(2, 1);
        r.pixels = vec![Color::splat(1.0), Color::splat(0.0)];
        a.pixels = vec![Color::splat(1.5), Color::splat(0.1)];
        let m = compare(&a, &r).unwrap();
        // Squared errors 0.25 and 0.01 per channel.
        assert!((m.rmse - (0.13f64).sqrt()).abs() < 1e-6);
        assert!((m.rel_mse - 0.5 * (0.25 / 1.01 + 0.01 / 0.01)).abs() < 1e-6);
        assert!((m.mape - 50.0).abs() < 1e-4);
        assert!(compare(&a, &LayerImage::new(1, 1)).is_err());
        // Masking out the second pixel leaves the first one's figures alone.
        let m = compare_masked(&a, &r, Some(&[true, false])).unwrap();
        assert!((m.rmse - 0.5).abs() < 1e-6);
        assert!((m.rel_mse - 0.25 / 1.01).abs() < 1e-6);
        assert!((m.mape - 50.0).abs() < 1e-4);
        assert!(
            compare_masked(&a, &r, Some(&[true])).is_err(),
            "mask of another size"
        );
    }
}

/// A discrete distribution sampled in O(1) with Walker's alias method (Vose's construction),
/// so that a million emissive triangles cost no more to choose from than one.
#[derive(Clone, Debug, Default)]
pub struct Distribution1D {
    pmf: Vec<f32>,
    /// Per bucket: probability of keeping the bucket, and its alias.
    buckets: Vec<(f32, u32)>,
}

impl Distribution1D {
    /// Weights that are negative, NaN or infinite count as zero. All-zero weights give an
    /// empty distribution (nothing can be sampled).
    pub fn new(weights: &[f32]) -> Self {
        let clean: Vec<f64> = weights
            .iter()
            .map(|&w| {
                if w.is_finite() && w > 0.0 {
                    w as f64
                } else {
                    0.0
                }
            })
            .collect();
        let total: f64 = clean.iter().sum();
        if !(total > 0.0) {
            return Distribution1D {
                pmf: vec![0.0; weights.len()],
                buckets: Vec::new(),
            };
        }
        let n = clean.len();
        let pmf: Vec<f32> = clean.iter().map(|w| (w / total) as f32).collect();
        let mut scaled: Vec<f64> = clean.iter().map(|w| w / total * n as f64).collect();
        let mut buckets = vec![(1.0f32, 0u32); n];
        let (mut small, mut large): (Vec<usize>, Vec<usize>) =
            (0..n).partition(|&i| scaled[i] < 1.0);
        while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
            buckets[s] = (scaled[s] as f32, l as u32);
            scaled[l] -= 1.0 - scaled[s];
            if scaled[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        for i in small.into_iter().chain(large) {
            buckets[i] = (1.0, i as u32);
        }
        Distribution1D { pmf, buckets }
    }

    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// Returns (index, probability): `u_bucket` picks a bucket, `u_coin` decides between it
    /// and its alias. Two numbers, not one split in two, because an f32 has 24 bits: with a
    /// million entries a single number would leave the coin 4 bits, biasing the choice.
    #[inline]
    pub fn sample(&self, u_bucket: f32, u_coin: f32) -> Option<(usize, f32)> {
        let n = self.buckets.len();
        if n == 0 {
            return None;
        }
        let i = ((u_bucket * n as f32) as usize).min(n - 1);
        let (keep, alias) = self.buckets[i];
        let chosen = if u_coin < keep { i } else { alias as usize };
        let p = self.pmf[chosen];
        (p > 0.0).then_some((chosen, p))
    }

    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf.get(i).copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alias_table_matches_weights() {
        let w = [1.0, 0.0, 3.0, 0.5, f32::NAN, 2.5];
        let d = Distribution1D::new(&w);
        let n = 700_000;
        let mut counts = [0usize; 6];
        let mut rng = crate::sampler::Pcg32::new(1, 1);
        for _ in 0..n {
            let (i, p) = d.sample(rng.next_f32(), rng.next_f32()).unwrap();
            assert!((p - d.pmf(i)).abs() < 1e-7);
            counts[i] += 1;
        }
        let total = 7.0;
        for (i, &c) in counts.iter().enumerate() {
            let expected = if w[i].is_finite() { w[i] / total } else { 0.0 };
            assert!((c as f32 / n as f32 - expected).abs() < 0.003, "{i}: {c}");
        }
        assert!(Distribution1D::new(&[0.0, 0.0]).sample(0.5, 0.5).is_none());
    }

    /// A million non-uniform weights: per block of 4096 entries the chosen frequency matches
    /// the block's probability within four standard deviations (the case one shared random
    /// number got wrong).
    #[test]
    fn a_million_entries_are_chosen_in_proportion() {
        let n = 1 << 20;
        let w: Vec<f32> = (0..n).map(|i| 1.0 + ((i * 7919) % 13) as f32).collect();
        let d = Distribution1D::new(&w);
        let draws = 4_000_000;
        let mut counts = vec![0u32; n >> 12];
        let mut rng = crate::sampler::Pcg32::new(5, 3);
        for _ in 0..draws {
            let (i, _) = d.sample(rng.next_f32(), rng.next_f32()).unwrap();
            counts[i >> 12] += 1;
        }
        for (b, &c) in counts.iter().enumerate() {
            let p: f64 = (b << 12..(b + 1) << 12).map(|i| d.pmf(i) as f64).sum();
            let expected = p * draws as f64;
            let sd = (expected * (1.0 - p)).sqrt();
            assert!(
                (c as f64 - expected).abs() < 4.0 * sd,
                "block {b}: {c} vs {expected:.0} ± {sd:.0}"
            );
        }
    }
}

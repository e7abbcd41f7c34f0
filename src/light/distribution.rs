/// A discrete distribution sampled in O(1) with Walker's alias method (Vose's construction),
/// so that a million emissive triangles cost no more to choose from than one.
#[derive(Clone, Debug, Default)]
pub struct Distribution1D {
    pmf: Vec<f32>,
    /// Per bucket: the probability of keeping it, its alias, and both outcomes' pmf.
    buckets: Vec<Bucket>,
}

/// An alias-table bucket with both of its outcomes' probabilities, so that a draw reads one
/// 16-byte entry, not the bucket and then the pmf of the outcome at another address.
#[derive(Clone, Copy, Debug, Default)]
struct Bucket {
    keep: f32,
    alias: u32,
    pmf: f32,
    alias_pmf: f32,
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
        let buckets = buckets
            .into_iter()
            .enumerate()
            .map(|(i, (keep, alias))| Bucket {
                keep,
                alias,
                pmf: pmf[i],
                alias_pmf: pmf[alias as usize],
            })
            .collect();
        Distribution1D { pmf, buckets }
    }

    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// Returns (index, probability). The two numbers are joined into one 48-bit integer
    /// `x` (`u_bucket` gives the high 24 bits, `u_coin` the low 24; the samplers' numbers are
    /// multiples of 2⁻²⁴), and `x·n / 2⁴⁸` is read as a fixed-point number: its integer part is
    /// the bucket and its fraction the coin between the bucket and its alias (the fraction is
    /// uniform within a bucket because `x` is). Each bucket is then drawn by ⌊2⁴⁸/n⌋ or
    /// ⌈2⁴⁸/n⌉ values of `x`, a relative error below n/2⁴⁸ (4·10⁻⁹ for a million lights).
    /// Picking the bucket from one 24-bit number instead gave bucket i the ⌊(i+1)·2²⁴/n⌋ −
    /// ⌊i·2²⁴/n⌋ inputs that land on it, which is 1/n only when n is a power of two: at 10⁶
    /// lights the pmf was off by −4.6% to +1.3% per light, and above 2²⁴ lights some could
    /// never be drawn.
    #[inline]
    pub fn sample(&self, u_bucket: f32, u_coin: f32) -> Option<(usize, f32)> {
        let n = self.buckets.len();
        if n == 0 {
            return None;
        }
        const SCALE: f32 = (1u32 << 24) as f32;
        let bits = |u: f32| ((u * SCALE) as u64).min((1 << 24) - 1);
        let x = (bits(u_bucket) << 24) | bits(u_coin);
        let fixed = x as u128 * n as u128;
        let i = ((fixed >> 48) as usize).min(n - 1);
        let coin = (fixed as u64 & ((1 << 48) - 1)) as f64 * (1.0 / (1u64 << 48) as f64);
        let b = self.buckets[i];
        let (chosen, p) = if coin < b.keep as f64 {
            (i, b.pmf)
        } else {
            (b.alias as usize, b.alias_pmf)
        };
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

    /// Per light, not pooled: at n = 10⁶ + 1 and 3·10⁶ non-uniform weights, the counts of
    /// tens of millions of draws (from the samplers' own 24-bit numbers) pass a χ² test
    /// against n·pmf, each light on its own. A pmf off by a percent or two per light (what a
    /// bucket drawn from one 24-bit number gave) moves the statistic by tens of its standard
    /// deviations; pooled blocks of thousands of lights averaged that away.
    #[test]
    fn every_one_of_millions_of_lights_is_chosen_with_its_pmf() {
        use rayon::prelude::*;
        for (n, draws) in [(1_000_001usize, 40_000_000u64), (3_000_000, 60_000_000)] {
            let w: Vec<f32> = (0..n).map(|i| 1.0 + ((i * 7919) % 13) as f32).collect();
            let d = Distribution1D::new(&w);
            let chunks = 64u64;
            let counts = (0..chunks)
                .into_par_iter()
                .map(|c| {
                    let mut rng = crate::sampler::Pcg32::new(5, c);
                    let mut counts = vec![0u32; n];
                    for _ in 0..draws / chunks {
                        let (i, p) = d.sample(rng.next_f32(), rng.next_f32()).unwrap();
                        debug_assert_eq!(p, d.pmf(i));
                        counts[i] += 1;
                    }
                    counts
                })
                .reduce_with(|mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                })
                .unwrap();
            // Pearson's statistic; for Poisson counts each term has mean 1 and variance
            // 2 + 1/e (so small expected counts are accounted for exactly).
            let (mut chi2, mut var) = (0.0f64, 0.0f64);
            for (i, &c) in counts.iter().enumerate() {
                let e = d.pmf(i) as f64 * draws as f64;
                chi2 += (c as f64 - e).powi(2) / e;
                var += 2.0 + 1.0 / e;
            }
            let z = (chi2 - n as f64) / var.sqrt();
            println!("{n} lights, {draws} draws: chi2 {chi2:.0}, z {z:.2}");
            assert!(
                z.abs() < 5.0,
                "{n} lights: chi2 {chi2:.0} is {z:.1} sd from {n}"
            );
        }
    }
}

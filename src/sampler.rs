//! Sample streams that depend only on (seed, pixel, sample index, dimension), never on which
//! thread draws them, so a render is reproducible whatever the thread count.
//!
//! Two kinds:
//! - `independent`: a PCG32 stream (O'Neill 2014) seeded from a hash of (seed, pixel, index).
//! - `sobol`: Owen-scrambled Sobol points, padded two dimensions at a time, with the sample index
//!   shuffled per pixel and per dimension pair (Burley, "Practical Hash-based Owen Scrambling",
//!   JCGT 2020). Every prefix of 2^k samples of a pixel is then a (0, k, 2)-net in each pair.

use glam::Vec2;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    Independent,
    Sobol,
}

impl SamplerKind {
    pub const NAMES: [&'static str; 2] = ["independent", "sobol"];

    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Independent => "independent",
            SamplerKind::Sobol => "sobol",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "independent" => Some(SamplerKind::Independent),
            "sobol" => Some(SamplerKind::Sobol),
            _ => None,
        }
    }
}

/// The per-sample stream handed to an integrator.
pub struct Sampler {
    kind: SamplerKind,
    pcg: Pcg32,
    /// Hash of (seed, pixel) for the Sobol scrambles.
    pixel_hash: u32,
    /// The sample index with its bits reversed: the form the index shuffle works on.
    index_reversed: u32,
    dimension: u32,
}

impl Sampler {
    /// The stream of sample `index` of pixel `pixel` (a linear pixel id, or any other stable id
    /// such as a light-path number) under `seed`.
    #[inline]
    pub fn new(kind: SamplerKind, seed: u64, pixel: u64, index: u64) -> Self {
        let pixel_hash = mix64(seed ^ mix64(pixel.wrapping_add(0x9E37_79B9_7F4A_7C15))) as u32;
        let pcg = match kind {
            SamplerKind::Independent => {
                let stream = mix64(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ pixel);
                Pcg32::new(
                    mix64(stream ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03)),
                    stream,
                )
            }
            SamplerKind::Sobol => Pcg32 { state: 0, inc: 1 }, // unused
        };
        Sampler {
            kind,
            pcg,
            pixel_hash,
            index_reversed: (index as u32).reverse_bits(),
            dimension: 0,
        }
    }

    #[inline(always)]
    pub fn next_1d(&mut self) -> f32 {
        match self.kind {
            SamplerKind::Independent => self.pcg.next_f32(),
            SamplerKind::Sobol => {
                let d = self.dimension;
                self.dimension += 1;
                let (i, hash) = self.shuffled_index(d);
                to_unit_f32(sobol0_scrambled(i, scramble_seed(hash, 0)))
            }
        }
    }

    /// The per-dimension-pair shuffle of the sample index (Burley 2020, §4): a nested uniform
    /// scramble of the index, so each prefix of 2^k samples is still the same net, visited in
    /// an order that is independent between pairs.
    #[inline]
    fn shuffled_index(&self, d: u32) -> (u32, u32) {
        let hash = hash_u32(self.pixel_hash ^ d.wrapping_mul(0x68E3_1DA4));
        (laine_karras(self.index_reversed, hash).reverse_bits(), hash)
    }

    #[inline(always)]
    pub fn next_2d(&mut self) -> Vec2 {
        match self.kind {
            SamplerKind::Independent => Vec2::new(self.pcg.next_f32(), self.pcg.next_f32()),
            SamplerKind::Sobol => {
                let d = self.dimension;
                self.dimension += 2;
                let (i, hash) = self.shuffled_index(d);
                let x = sobol0_scrambled(i, scramble_seed(hash, 0));
                let y = laine_karras(sobol1_reversed(i), scramble_seed(hash, 1)).reverse_bits();
                Vec2::new(to_unit_f32(x), to_unit_f32(y))
            }
        }
    }
}

impl Sampler {
    /// `N` consecutive [`Sampler::next_2d`] values, the same numbers in the same order; Sobol
    /// computes them four pairs at a time in AVX2 lanes where the processor has it (a path
    /// vertex's dimensions are drawn this way, so their hash chains run side by side).
    #[inline(always)]
    pub fn next_2d_array<const N: usize>(&mut self) -> [Vec2; N] {
        let mut out = [Vec2::ZERO; N];
        let mut k = 0;
        #[cfg(target_arch = "x86_64")]
        if self.kind == SamplerKind::Sobol && crate::simd::has_avx2_fma() {
            // A tail of two or three pairs takes one more call and drops the lanes it does not
            // need: the lanes run side by side, so two pairs from one call cost less than two
            // scalar chains (a light sub-path's vertex draws two pairs, its start three).
            while k + 2 <= N {
                // SAFETY: the processor has AVX2 (checked just above).
                let four = unsafe {
                    x86::sobol_4x2d(self.pixel_hash, self.index_reversed, self.dimension)
                };
                let take = (N - k).min(4);
                out[k..k + take].copy_from_slice(&four[..take]);
                self.dimension += 2 * take as u32;
                k += take;
            }
        }
        for v in &mut out[k..] {
            *v = self.next_2d();
        }
        out
    }
}

/// The scramble seed of coordinate `k` of a dimension pair: an independent hash of the pair's
/// hash per coordinate, as Burley's per-dimension seeds are. (Cheaper derivations such as odd
/// multiples of one hash tie the seeds' low bits, and so the coordinates' top-digit flips.)
#[inline(always)]
fn scramble_seed(pair_hash: u32, k: u32) -> u32 {
    hash_u32(pair_hash ^ SALT[k as usize])
}

const SALT: [u32; 2] = [0x0B5D_4E37, 0x3C6E_F372];

/// Largest f32 below one: keeps `u * n` strictly below `n` when picking among n items.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

#[inline]
fn to_unit_f32(x: u32) -> f32 {
    ((x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)).min(ONE_MINUS_EPSILON)
}

/// PCG32 (XSH-RR output of a 64-bit LCG), O'Neill, "PCG: A Family of Simple Fast
/// Space-Efficient Statistically Good Algorithms for Random Number Generation" (2014).
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = Pcg32 {
            state: 0,
            inc: (stream << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        to_unit_f32(self.next_u32())
    }
}

/// SplitMix64's finaliser: a good 64-bit mixing function.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 32-bit integer hash (the "lowbias32" of Wellons' hash prospector).
#[inline]
fn hash_u32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^ (x >> 16)
}

/// Sobol's second dimension, from the primitive polynomial x + 1 with m_1 = 1 (so
/// m_k = m_{k−1} ⊕ 2 m_{k−1}: row k of Pascal's triangle mod 2), as direction numbers v_k:
/// bit k of the index toggles v_k. The first dimension is van der Corput, i.e. bit reversal.
#[cfg(test)]
const fn sobol1_directions() -> [u32; 32] {
    let mut v = [0u32; 32];
    let mut m: u32 = 1;
    let mut k = 0;
    while k < 32 {
        v[k] = m << (31 - k);
        m ^= m << 1;
        k += 1;
    }
    v
}

/// Sobol's second dimension of `index`, bit-reversed (the form the scramble works on).
/// With v_k = m_k << (31 − k), bit q of the reversed point is the XOR of C(k, q) mod 2 over
/// the index bits k; by Lucas' theorem C(k, q) is odd exactly when q's bits are a subset of
/// k's, so the point is the superset-XOR transform of the index: five shift-and-mask steps,
/// one per bit of a bit position (no tables, so it vectorises).
#[inline(always)]
fn sobol1_reversed(index: u32) -> u32 {
    let mut r = index;
    r ^= (r >> 1) & 0x5555_5555;
    r ^= (r >> 2) & 0x3333_3333;
    r ^= (r >> 4) & 0x0F0F_0F0F;
    r ^= (r >> 8) & 0x00FF_00FF;
    r ^= (r >> 16) & 0x0000_FFFF;
    r
}

/// Owen-scrambled first dimension: Sobol's first dimension is the bit reversal of the index,
/// so its scramble needs no reversal of its own: reverse(LK(reverse(reverse(i)))).
#[inline]
fn sobol0_scrambled(index: u32, seed: u32) -> u32 {
    laine_karras(index, seed).reverse_bits()
}

/// The Laine–Karras style hash that, applied to a bit-reversed value, Owen-scrambles it: each
/// bit is flipped depending only on the bits above it (Burley 2020, listing 2, with Vegdahl's
/// improved constants). Owen scrambling of x is reverse(laine_karras(reverse(x))).
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x ^= x.wrapping_mul(0x3D20_ADEA);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6C56);
    x ^= x.wrapping_mul(0x53A2_2864);
    x
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! Four dimension pairs of the Sobol stream at once: every scalar step of
    //! `Sampler::next_2d` (hashes, Laine–Karras scrambles, bit reversals, Sobol's second
    //! dimension) is integer arithmetic that maps lane for lane onto AVX2.

    use glam::Vec2;
    use std::arch::x86_64::*;

    /// Each nibble value's bits reversed, as the low nibble and as the high nibble of a byte,
    /// and the byte order of each 32-bit lane reversed: bit reversal by PSHUFB.
    const REVERSED_NIBBLE: [u8; 16] = [
        0x0, 0x8, 0x4, 0xC, 0x2, 0xA, 0x6, 0xE, 0x1, 0x9, 0x5, 0xD, 0x3, 0xB, 0x7, 0xF,
    ];
    const REVERSED_NIBBLE_HIGH: [u8; 16] = {
        let mut t = [0u8; 16];
        let mut i = 0;
        while i < 16 {
            t[i] = REVERSED_NIBBLE[i] << 4;
            i += 1;
        }
        t
    };
    const BYTE_SWAP: [u8; 16] = [3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12];

    #[inline(always)]
    unsafe fn table(t: &[u8; 16]) -> __m256i {
        _mm256_broadcastsi128_si256(_mm_loadu_si128(t.as_ptr() as *const __m128i))
    }

    #[inline(always)]
    unsafe fn times(x: __m256i, c: u32) -> __m256i {
        _mm256_mullo_epi32(x, _mm256_set1_epi32(c as i32))
    }

    /// `super::hash_u32`, lane-wise.
    #[inline(always)]
    unsafe fn hash(mut x: __m256i) -> __m256i {
        x = _mm256_xor_si256(x, _mm256_srli_epi32::<16>(x));
        x = times(x, 0x7FEB_352D);
        x = _mm256_xor_si256(x, _mm256_srli_epi32::<15>(x));
        x = times(x, 0x846C_A68B);
        _mm256_xor_si256(x, _mm256_srli_epi32::<16>(x))
    }

    /// `super::laine_karras`, lane-wise.
    #[inline(always)]
    unsafe fn laine_karras(mut x: __m256i, seed: __m256i) -> __m256i {
        x = _mm256_xor_si256(x, times(x, 0x3D20_ADEA));
        x = _mm256_add_epi32(x, seed);
        let odd = _mm256_or_si256(_mm256_srli_epi32::<16>(seed), _mm256_set1_epi32(1));
        x = _mm256_mullo_epi32(x, odd);
        x = _mm256_xor_si256(x, times(x, 0x0552_6C56));
        _mm256_xor_si256(x, times(x, 0x53A2_2864))
    }

    /// `u32::reverse_bits`, lane-wise.
    #[inline(always)]
    unsafe fn reverse_bits(x: __m256i) -> __m256i {
        let nibble = _mm256_set1_epi8(0x0f);
        let low = _mm256_and_si256(x, nibble);
        let high = _mm256_and_si256(_mm256_srli_epi16::<4>(x), nibble);
        let bytes = _mm256_or_si256(
            _mm256_shuffle_epi8(table(&REVERSED_NIBBLE_HIGH), low),
            _mm256_shuffle_epi8(table(&REVERSED_NIBBLE), high),
        );
        _mm256_shuffle_epi8(bytes, table(&BYTE_SWAP))
    }

    /// `super::sobol1_reversed`, lane-wise.
    #[inline(always)]
    unsafe fn sobol1_reversed(mut r: __m256i) -> __m256i {
        let step = |r: __m256i, shifted: __m256i, mask: u32| {
            _mm256_xor_si256(r, _mm256_and_si256(shifted, _mm256_set1_epi32(mask as i32)))
        };
        r = step(r, _mm256_srli_epi32::<1>(r), 0x5555_5555);
        r = step(r, _mm256_srli_epi32::<2>(r), 0x3333_3333);
        r = step(r, _mm256_srli_epi32::<4>(r), 0x0F0F_0F0F);
        r = step(r, _mm256_srli_epi32::<8>(r), 0x00FF_00FF);
        step(r, _mm256_srli_epi32::<16>(r), 0x0000_FFFF)
    }

    /// The pairs of dimensions `dimension`, +2, +4, +6 of the stream of `Sampler::next_2d`,
    /// bit for bit. Lanes 0–3 work on the four pairs' first coordinates, lanes 4–7 on their
    /// second; the index shuffle, whose result both need, runs in all eight.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[inline(always)]
    pub unsafe fn sobol_4x2d(pixel_hash: u32, index_reversed: u32, dimension: u32) -> [Vec2; 4] {
        let d = _mm256_add_epi32(
            _mm256_set1_epi32(dimension as i32),
            _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6),
        );
        let pair_hash = hash(_mm256_xor_si256(
            _mm256_set1_epi32(pixel_hash as i32),
            times(d, 0x68E3_1DA4),
        ));
        let index = reverse_bits(laine_karras(
            _mm256_set1_epi32(index_reversed as i32),
            pair_hash,
        ));
        // First coordinates: the index itself (van der Corput, kept reversed); second: Sobol's
        // second dimension, reversed.
        let values = _mm256_blend_epi32::<0b1111_0000>(index, sobol1_reversed(index));
        let salt = _mm256_set_m128i(
            _mm_set1_epi32(super::SALT[1] as i32),
            _mm_set1_epi32(super::SALT[0] as i32),
        );
        let seeds = hash(_mm256_xor_si256(pair_hash, salt));
        let points = reverse_bits(laine_karras(values, seeds));
        let unit = _mm256_mul_ps(
            _mm256_cvtepi32_ps(_mm256_srli_epi32::<8>(points)),
            _mm256_set1_ps(1.0 / (1u32 << 24) as f32),
        );
        let mut u = [0.0f32; 8];
        _mm256_storeu_ps(u.as_mut_ptr(), unit);
        // `to_unit_f32`'s clamp is a no-op: (2²⁴ − 1)/2²⁴ is ONE_MINUS_EPSILON itself.
        [
            Vec2::new(u[0], u[4]),
            Vec2::new(u[1], u[5]),
            Vec2::new(u[2], u[6]),
            Vec2::new(u[3], u[7]),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 stream is the scalar stream, bit for bit, at any starting dimension: compared
    /// by calling the AVX2 routine itself (`next_2d_array` falls back to the scalar one without
    /// AVX2, which would compare the scalar stream with itself). Skipped, and said so, where the
    /// processor has no AVX2; both paths are held to the net property below in any case.
    #[test]
    fn batched_and_sequential_sobol_agree() {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2_fma() {
            for (pixel, index) in [(0u64, 0u64), (7, 1), (12345, 99), (1 << 40, 1 << 20)] {
                for skip in [0, 1, 3] {
                    let mut one = Sampler::new(SamplerKind::Sobol, 11, pixel, index);
                    for _ in 0..skip {
                        one.next_1d();
                    }
                    let (hash, rev, dim) = (one.pixel_hash, one.index_reversed, one.dimension);
                    let seq: Vec<Vec2> = (0..8).map(|_| one.next_2d()).collect();
                    // SAFETY: the processor has AVX2 (checked above).
                    let simd = unsafe {
                        let mut v = x86::sobol_4x2d(hash, rev, dim).to_vec();
                        v.extend(x86::sobol_4x2d(hash, rev, dim + 8));
                        v
                    };
                    assert_eq!(seq, simd, "pixel {pixel} index {index} skip {skip}");
                }
            }
            return;
        }
        eprintln!("NOTICE: no AVX2 on this processor: the AVX2 Sobol stream is not compared");
    }

    /// `next_2d_array`, whichever path it takes on this processor, gives the numbers of
    /// `next_2d` in order, and each of its pairs over the first 2^k samples of a pixel is a
    /// (0, k, 2)-net: the property the AVX2 path must keep, checked here by counting.
    #[test]
    fn batched_pairs_are_the_sequential_ones_and_nets() {
        let k = 6u32;
        let n = 1usize << k;
        let arrays: Vec<[Vec2; 6]> = (0..n as u64)
            .map(|i| {
                let mut s = Sampler::new(SamplerKind::Sobol, 3, 77, i);
                let mut t = Sampler::new(SamplerKind::Sobol, 3, 77, i);
                let a: [Vec2; 6] = s.next_2d_array();
                let b: Vec<Vec2> = (0..6).map(|_| t.next_2d()).collect();
                assert_eq!(a.to_vec(), b);
                a
            })
            .collect();
        for pair in 0..6 {
            for bx in 0..=k {
                let (nx, ny) = (1usize << bx, 1usize << (k - bx));
                let mut cells = vec![0u32; n];
                for a in &arrays {
                    let p = a[pair];
                    let cx = ((p.x * nx as f32) as usize).min(nx - 1);
                    let cy = ((p.y * ny as f32) as usize).min(ny - 1);
                    cells[cy * nx + cx] += 1;
                }
                assert!(
                    cells.iter().all(|&c| c == 1),
                    "pair {pair}, shape {nx}x{ny}"
                );
            }
        }
    }

    /// Arrays of one to eight pairs, including the tails of two or three pairs that take part
    /// of a four-pair call, give `next_2d`'s numbers and leave the stream where `next_2d` would.
    /// Without AVX2 both sides are the scalar stream, and the test says so.
    #[test]
    fn arrays_of_any_length_continue_the_sequential_stream() {
        if !crate::simd::has_avx2_fma() {
            eprintln!("NOTICE: no AVX2 on this processor: next_2d_array is the scalar stream");
        }
        fn check<const N: usize>() {
            for index in [0u64, 5, 1 << 19] {
                let mut s = Sampler::new(SamplerKind::Sobol, 9, 4242, index);
                let mut t = Sampler::new(SamplerKind::Sobol, 9, 4242, index);
                let a: [Vec2; N] = s.next_2d_array();
                let b: Vec<Vec2> = (0..N).map(|_| t.next_2d()).collect();
                assert_eq!(a.to_vec(), b, "N = {N}, index {index}");
                assert_eq!(s.dimension, t.dimension, "N = {N}, index {index}");
                assert_eq!(s.next_2d(), t.next_2d(), "after N = {N}, index {index}");
            }
        }
        check::<1>();
        check::<2>();
        check::<3>();
        check::<4>();
        check::<5>();
        check::<6>();
        check::<7>();
        check::<8>();
    }

    #[test]
    fn sobol1_transform_matches_the_bitwise_product() {
        let v = sobol1_directions();
        for i in [0u32, 1, 2, 3, 255, 256, 0xDEAD_BEEF, u32::MAX] {
            let mut x = 0;
            for (k, d) in v.iter().enumerate() {
                if i & (1 << k) != 0 {
                    x ^= d;
                }
            }
            assert_eq!(sobol1_reversed(i).reverse_bits(), x);
        }
        // Sobol's second dimension in binary (not Gray-code) order: 0, 1/2, 3/4, 1/4, 5/8, 1/8.
        let first: Vec<f64> = (0..6)
            .map(|i| sobol1_reversed(i).reverse_bits() as f64 / 4294967296.0)
            .collect();
        assert_eq!(first, vec![0.0, 0.5, 0.75, 0.25, 0.625, 0.125]);
    }

    #[test]
    fn streams_are_deterministic() {
        for kind in [SamplerKind::Independent, SamplerKind::Sobol] {
            let mut a = Sampler::new(kind, 5, 1234, 17);
            let mut b = Sampler::new(kind, 5, 1234, 17);
            for _ in 0..10 {
                assert_eq!(a.next_2d(), b.next_2d());
                assert_eq!(a.next_1d(), b.next_1d());
            }
            let mut c = Sampler::new(kind, 6, 1234, 17);
            assert_ne!(Sampler::new(kind, 5, 1234, 17).next_2d(), c.next_2d());
        }
    }

    /// The first 2^k scrambled Sobol points of a pixel must put exactly one point in each of
    /// the 2^k elementary intervals of every shape (a (0,k,2)-net): that is what makes it
    /// low-discrepancy.
    #[test]
    fn sobol_prefixes_are_nets() {
        let k = 6u32;
        let n = 1usize << k;
        for pixel in [0u64, 99, 4096] {
            let pts: Vec<Vec2> = (0..n as u64)
                .map(|i| {
                    let mut s = Sampler::new(SamplerKind::Sobol, 1, pixel, i);
                    s.next_1d();
                    s.next_2d()
                })
                .collect();
            for bx in 0..=k {
                let (nx, ny) = (1usize << bx, 1usize << (k - bx));
                let mut cells = vec![0u32; n];
                for p in &pts {
                    let cx = ((p.x * nx as f32) as usize).min(nx - 1);
                    let cy = ((p.y * ny as f32) as usize).min(ny - 1);
                    cells[cy * nx + cx] += 1;
                }
                assert!(
                    cells.iter().all(|&c| c == 1),
                    "pixel {pixel}, shape {nx}x{ny}"
                );
            }
        }
    }

    #[test]
    fn sobol_and_independent_have_uniform_means() {
        for kind in [SamplerKind::Independent, SamplerKind::Sobol] {
            let n = 4096;
            let mut sum = [0.0f64; 3];
            for i in 0..n {
                let mut s = Sampler::new(kind, 9, 3, i);
                let a = s.next_1d();
                let b = s.next_2d();
                sum[0] += a as f64;
                sum[1] += b.x as f64;
                sum[2] += b.y as f64;
            }
            for s in sum {
                assert!(
                    (s / n as f64 - 0.5).abs() < 0.02,
                    "{kind:?}: {}",
                    s / n as f64
                );
            }
        }
    }
}

//! Run-time choice of an AVX2 + FMA build of the hot loops.
//!
//! The hot paths (BVH traversal, sampling, shading) are `#[inline]`, so an integrator's walk
//! marked `#[inline(always)]` and called from a
//! `#[target_feature(enable = "avx2,fma,popcnt,lzcnt,bmi1,bmi2")]` wrapper is compiled a second
//! time for those instructions. On the reference machine that was 8–15% more samples per
//! CPU-second, and the binary still runs on any x86-64.
//!
//! The bit-manipulation set (POPCNT, LZCNT, BMI1, BMI2) comes with AVX2 on every processor
//! that has it, but is a feature of its own: without it `count_ones` in the traversal's
//! child-rank step was a multiply-and-shift sequence on the critical path of every node visit.
//! Enabling it made closest-hit and shadow rays 5–10% faster (mis's recorded rays replayed on
//! cornell-box, lamp-caustic, veach-mis and glass-ball, one thread, wall time).

/// True when this processor can run the AVX2 copies: AVX2, FMA and the bit-manipulation set
/// they are compiled with. Asked once per ray query, so the answer is kept in one byte: six
/// `is_x86_feature_detected!` checks were about 45 instructions a query (3% of a traversal's
/// instructions on glass-ball, by callgrind).
#[inline(always)]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        match DETECTED.load(std::sync::atomic::Ordering::Relaxed) {
            2 => true,
            1 => false,
            _ => detect(),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What [`has_avx2_fma`] found: 0 not asked yet, 1 no, 2 yes.
#[cfg(target_arch = "x86_64")]
static DETECTED: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn detect() -> bool {
    // `BIDIRLAB_NO_AVX2=1` keeps the baseline build, to measure what the AVX2 copies buy on
    // a given processor (`bench`'s first line says which build ran): on a Zen 1, whose AVX2
    // units are 128 bits wide, they still bought 1.3–1.5× samples/s (`mis`, `light`).
    let yes = !crate::env_flag("BIDIRLAB_NO_AVX2")
        && std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
        && std::is_x86_feature_detected!("popcnt")
        && std::is_x86_feature_detected!("lzcnt")
        && std::is_x86_feature_detected!("bmi1")
        && std::is_x86_feature_detected!("bmi2");
    DETECTED.store(
        if yes { 2 } else { 1 },
        std::sync::atomic::Ordering::Relaxed,
    );
    yes
}

/// Asks the processor to bring the cache line holding `address` into its L1 cache. A hint:
/// a prefetch reads nothing architecturally and cannot fault, so any address may be given.
/// A no-op off x86-64.
#[inline(always)]
pub fn prefetch<T>(address: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: PREFETCHT0 does not access memory architecturally; it never faults.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(address.cast())
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = address;
}

/// Runs `f` compiled for AVX2 + FMA and the bit-manipulation set where the processor has them,
/// else as built. `f` and what it calls must be `#[inline(always)]` to be compiled into the
/// AVX2 copy (LLVM may inline a function into a caller with more features, never the other
/// way): pass an `#[inline(always)]` closure whose body calls an `#[inline(always)]` function.
///
/// Every walk that runs through here (the path tracer's, the light and camera sub-paths', a
/// band of camera samples, `photon`'s and `vpl`'s camera phases) is its own copy of `avx2`,
/// but `perf report` names each `bidirlab::simd::with_avx2::avx2`; `perf annotate` on one
/// shows which walk it is by the source lines inlined into it.
#[inline(always)]
pub fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        #[target_feature(enable = "avx2,fma,popcnt,lzcnt,bmi1,bmi2")]
        unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the processor has AVX2, FMA and the bit-manipulation set (checked above).
        return unsafe { avx2(f) };
    }
    f()
}

//! Run-time choice of an AVX2 + FMA build of the hot loops.
//!
//! The hot paths (BVH traversal, sampling, shading) are `#[inline]`, so an integrator's walk
//! marked `#[inline(always)]` and called from a `#[target_feature(enable = "avx2,fma")]`
//! wrapper is compiled a second time for those instructions. On the reference machine that was
//! 8–15% more samples per CPU-second, and the binary still runs on any x86-64.

/// True when this processor can run the AVX2 + FMA copies (cached by the standard library).
#[inline]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

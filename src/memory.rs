//! How the process gives memory back to the system.
//!
//! glibc's allocator serves requests above its mmap threshold (128 KiB at start) with pages
//! of their own, returned to the system when freed, but raises that threshold to the size of
//! every such block freed (up to 32 MiB). A render frees a pass's light vertices (megabytes)
//! every pass, so from the second pass on they came from the threads' arenas, which keep
//! freed memory: `bdpt` on SmallVCM's box at 256² held 15 and 11 MiB in two rayon arenas
//! beside the 16 MiB of vertices in use. Fixing the thresholds turns that adjustment off; the
//! light phase keeps its own item vector from pass to pass instead (`pass::SPARE_ITEMS`), so
//! the pages it needs are not fresh (zeroed) ones every pass.
//!
//! Peak memory of `bidirlab render bench/smallvcm/smallvcm-box.gltf -i I -p rr_depth=1 --width
//! 256 --height 256 --max-depth 8 --threads 2 --time 2` (GNU time's maximum resident set),
//! before and after: `bdpt strategy_depth=0` 68 → 37 MiB, `vcm` 72–79 → 42 MiB, `vcm mode=ppm`
//! 70–85 → 41 MiB, `photon` 58–68 → 43 MiB; SmallVCM's `bpt` and `vcm` 54 and 52 MiB.

/// Fixes glibc's mmap threshold at its starting value, so blocks of 128 KiB and more are
/// always returned to the system when freed, and its trim threshold at 8 MiB. Call once,
/// before any thread starts. Linux with glibc only; elsewhere a no-op.
pub fn return_freed_memory_promptly() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes the allocator's parameters; it is called before any other
    // thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
        // Trimming the top of a heap only past 8 MiB free: returning every 128 KiB would
        // give back and fault in again the small blocks each pass allocates and frees.
        libc::mallopt(libc::M_TRIM_THRESHOLD, 8 << 20);
    }
}

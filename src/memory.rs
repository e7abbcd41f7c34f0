//! How the process gives memory back to the system.
//!
//! glibc's allocator serves requests above its mmap threshold (128 KiB at start) with pages
//! of their own, returned to the system when freed, but raises that threshold to the size of
//! every such block freed (up to 32 MiB). A render frees a pass's light vertices (megabytes)
//! every pass, so from the second pass on they came from the threads' arenas, which keep
//! freed memory: `bdpt` on SmallVCM's box at 256² held 15 and 11 MiB in two rayon arenas
//! beside the 16 MiB of vertices in use. Fixing the thresholds turns that adjustment off; a
//! pass's large vectors (light vertices, photons, the merge grid's arrays) are instead kept
//! from pass to pass ([`reuse`], [`keep`]), so the pages they need are not fresh (zeroed at
//! first touch) ones every pass.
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

/// How many emptied vectors are kept for the next pass: a pass of `photon` with a caustic map
/// leaves twelve (the traced photons, two maps' photons, positions as given and in bucket
/// order, indices and bucket starts, and its grid builds' two scratch arrays), `vcm` seven;
/// four to spare.
const KEPT_VECTORS: usize = 16;

/// Emptied vectors with their memory, each a `Vec<T>` of some `T`, for the next pass's
/// [`reuse`]. One store for the process, not one per thread: a session's passes run on
/// whichever thread of its pool `install` picks, so a per-thread store was found empty by
/// every other pass (peak memory then depended on which threads the passes landed on).
struct Kept {
    vectors: Vec<Box<dyn std::any::Any + Send>>,
}

impl Kept {
    const fn new() -> Self {
        Kept {
            vectors: Vec::new(),
        }
    }

    fn reuse<T: Send + 'static>(&mut self) -> Option<Vec<T>> {
        let i = self.vectors.iter().position(|v| v.is::<Vec<T>>())?;
        self.vectors
            .swap_remove(i)
            .downcast::<Vec<T>>()
            .ok()
            .map(|v| *v)
    }

    fn keep<T: Send + 'static>(&mut self, mut v: Vec<T>) {
        if v.capacity() > 0 && self.vectors.len() < KEPT_VECTORS {
            v.clear();
            self.vectors.push(Box::new(v));
        }
    }
}

static KEPT: std::sync::Mutex<Kept> = std::sync::Mutex::new(Kept::new());

fn kept() -> std::sync::MutexGuard<'static, Kept> {
    KEPT.lock().unwrap_or_else(|e| e.into_inner())
}

/// An empty vector of `T`s: one that [`keep`] left, with its memory, if there is one of that
/// type; otherwise a new one.
pub fn reuse<T: Send + 'static>() -> Vec<T> {
    kept().reuse().unwrap_or_default()
}

/// Empties `v` and keeps its memory for the next [`reuse`] of its type (at most
/// [`KEPT_VECTORS`] vectors; past that it is freed).
pub fn keep<T: Send + 'static>(v: Vec<T>) {
    kept().keep(v);
}

/// Frees every kept vector: a session calls it when it ends, so what its passes left does not
/// outlive it (a viewer switching from `vcm` to `mis` would otherwise keep the light vertices).
pub fn release_kept() {
    // Taken under the lock, freed after it (the guard is a temporary of this statement).
    let vectors = std::mem::take(&mut kept().vectors);
    drop(vectors);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kept vector is the next one reused of its type, emptied; another type gets none, and
    /// neither does a second reuse.
    #[test]
    fn a_kept_vector_is_the_next_one_reused() {
        let mut kept = Kept::new();
        let mut v: Vec<u64> = Vec::with_capacity(1000);
        v.push(7);
        let memory = v.as_ptr();
        kept.keep(v);
        assert!(kept.reuse::<u32>().is_none());
        let next: Vec<u64> = kept.reuse().expect("the kept vector");
        assert!(next.is_empty() && next.capacity() >= 1000);
        assert_eq!(next.as_ptr(), memory);
        assert!(kept.reuse::<u64>().is_none());
    }

    /// No more than KEPT_VECTORS are kept, whatever is handed back; vectors without memory are
    /// not kept at all.
    #[test]
    fn a_bounded_number_of_vectors_is_kept() {
        let mut kept = Kept::new();
        kept.keep(Vec::<u8>::new());
        assert!(kept.reuse::<u8>().is_none());
        for _ in 0..3 * KEPT_VECTORS {
            kept.keep(Vec::<u8>::with_capacity(16));
        }
        let reused = (0..3 * KEPT_VECTORS)
            .filter(|_| kept.reuse::<u8>().is_some())
            .count();
        assert_eq!(reused, KEPT_VECTORS);
    }
}

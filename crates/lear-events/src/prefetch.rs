//! A software prefetch hint, for the loops bound by random access to per-pixel tables (the
//! filters' state words, the voxel grid's sums): asking for the entry of an event a few events
//! ahead lets the cache misses of consecutive events overlap.

/// Hints the CPU to fetch `table[idx]` into the cache (a no-op off x86_64). Any `idx` is
/// allowed: out of range, it is a hint about an address that is never read.
#[inline(always)]
pub(crate) fn prefetch<T>(table: &[T], idx: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        let ptr = table.as_ptr().wrapping_add(idx) as *const i8;
        // SAFETY: prefetching is a hint without memory access semantics: any address is allowed.
        unsafe { std::arch::x86_64::_mm_prefetch(ptr, std::arch::x86_64::_MM_HINT_T0) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (table, idx);
}

//! Keeping freed memory for reuse.
//!
//! glibc's malloc serves requests above 32 MB (and, by its dynamic threshold, many smaller
//! ones) with fresh `mmap`s and unmaps them on free, so every large activation of a forward
//! or backward pass is paged in again, zeroed by the kernel, page by page. On the project's
//! 2-core VM this made a `relu` over a 35 MB tensor 3-4x slower than over reused memory
//! (`cargo run --release -p uav-policy --example attention`, with and without
//! `UAV_SYSTEM_MALLOC=1`). Binaries that run the
//! network call [`keep_freed_memory`] first: every allocation then comes from the heap,
//! and freed memory stays there for the next pass. The price is that a process keeps its
//! peak memory until it ends.

/// Makes glibc's malloc serve every request from its heap and never return freed memory
/// to the system. Does nothing on other C libraries, or where `UAV_SYSTEM_MALLOC` is set
/// (to compare).
pub fn keep_freed_memory() {
    if std::env::var_os("UAV_SYSTEM_MALLOC").is_some() {
        return;
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes the allocator's tuning; it is called before the
    // allocations it affects and takes plain integers.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}

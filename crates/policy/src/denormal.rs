//! Subnormal numbers flushed to zero.
//!
//! A trained policy's activations and gradients can fall into the subnormal range of f32,
//! where x86 cores take a slow path for every operation on them. On this project's 2-core
//! VM, one update (64 episodes) of a 20x6 policy trained for 640 episodes played in 1.99 s
//! with subnormals flushed and 2.74 s without, and learned in 6.74 s and 7.00 s
//! (`orchestrator bench update` with `init_from`, with and without `UAV_KEEP_DENORMALS=1`,
//! one run each). Binaries that run the network call
//! [`flush_denormals`] first, as `torch.set_flush_denormal(True)` does in Python (tch has
//! no binding): results that would be subnormal become zero, and subnormal inputs read as
//! zero. The control register is per thread, and a new thread starts with its creator's, so
//! the call comes before libtorch or rayon start their threads.

/// Sets flush-to-zero and denormals-are-zero on this thread (and the threads it starts
/// later). Does nothing off x86-64, or where `UAV_KEEP_DENORMALS` is set (to compare).
pub fn flush_denormals() {
    if std::env::var_os("UAV_KEEP_DENORMALS").is_some() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        /// MXCSR's flush-to-zero (bit 15) and denormals-are-zero (bit 6) flags.
        const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr and ldmxcsr read and write this thread's SSE control register
        // through a pointer to a local u32; setting FTZ and DAZ changes only how subnormal
        // floats are rounded, never memory or control flow.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr |= FTZ_DAZ;
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn subnormal_results_become_zero() {
        std::thread::spawn(|| {
            let tiny = std::hint::black_box(f32::MIN_POSITIVE);
            assert!((tiny / 4.0) > 0.0, "subnormal before");
            super::flush_denormals();
            assert_eq!(std::hint::black_box(tiny) / 4.0, 0.0, "flushed after");
        })
        .join()
        .unwrap();
    }
}

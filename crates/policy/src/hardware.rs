//! What the machine computes natively, where it decides the number format of inference.

use tch::Device;

/// Whether `device` computes bfloat16 matrix products natively: a CUDA GPU, or a CPU with
/// AVX512-BF16 (every x86 CPU with AMX has it) or Arm's BF16 instructions.
///
/// Elsewhere libtorch emulates bfloat16 and a forward pass costs several times its f32 time:
/// rl-greedy at 50x10 took 6.7 s per instance in bfloat16 and 0.71 s in f32 on an AMD EPYC
/// (Zen 3) without it (`orchestrator bench decode --scales 50x10 --methods rl-greedy
/// --precision bf16` against `--precision f32`).
pub fn native_bf16(device: Device) -> bool {
    match device {
        Device::Cpu => cpu_has_bf16(),
        _ => true,
    }
}

#[cfg(target_arch = "x86_64")]
fn cpu_has_bf16() -> bool {
    std::arch::is_x86_feature_detected!("avx512bf16")
}

#[cfg(target_arch = "aarch64")]
fn cpu_has_bf16() -> bool {
    std::arch::is_aarch64_feature_detected!("bf16")
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
fn cpu_has_bf16() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CPU's answer is its features' (`bf16_inference_stays_close_to_f32` checks what
    /// `auto` does with it); a GPU always has bfloat16.
    #[test]
    fn gpus_compute_bfloat16_natively() {
        assert!(native_bf16(Device::Cuda(0)));
    }
}

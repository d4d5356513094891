//! `--device cpu|cuda|auto`: CUDA is loaded at run time, so one build serves both.

use anyhow::bail;
use tch::Device;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Choice {
    Auto,
    Cpu,
    Cuda,
}

impl Choice {
    pub fn resolve(self) -> anyhow::Result<Device> {
        match self {
            Choice::Cpu => Ok(Device::Cpu),
            Choice::Auto => Ok(if load_cuda() {
                Device::Cuda(0)
            } else {
                Device::Cpu
            }),
            Choice::Cuda => {
                if load_cuda() {
                    Ok(Device::Cuda(0))
                } else {
                    bail!(
                        "--device cuda: no CUDA device, or libtorch_cuda.so could not be loaded \
                         (the CPU-minimal install has no CUDA libraries: pip install torch==2.11.0 \
                         into .venv brings them)"
                    )
                }
            }
        }
    }
}

/// The linker drops libtorch_cuda.so (it is linked as-needed), so load it before asking.
fn load_cuda() -> bool {
    let loaded = std::env::var("LIBTORCH")
        .ok()
        .map(|lt| format!("{lt}/lib/libtorch_cuda.so"))
        .into_iter()
        .chain(std::iter::once("libtorch_cuda.so".to_string()))
        .any(|path| {
            let c = std::ffi::CString::new(path).unwrap();
            // SAFETY: dlopen with a valid C string; the handle is kept for the process.
            !unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL) }.is_null()
        });
    loaded && tch::Cuda::is_available()
}

/// Warns where bfloat16 was asked for on a device that only emulates it (no AVX512-BF16,
/// AMX or Arm BF16), where it runs several times slower than f32; `what` names the work.
pub fn warn_if_bf16_is_emulated(device: Device, what: &str) {
    if !uav_policy::native_bf16(device) {
        tracing::warn!(
            "{what} in bf16 on a CPU without native bfloat16 (no AVX512-BF16 or AMX): \
             libtorch emulates it, several times slower than f32 (`precision = \"f32\"` in a \
             training file, `--precision f32` or `auto` for decoding)"
        );
    }
}

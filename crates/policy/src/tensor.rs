//! Tensors over memory the caller owns: how records are read where they lie.

use tch::{Device, Kind, Tensor};

/// A read-only tensor over `data` without copying it.
///
/// # Safety
/// The tensor, and every view of it, must be dropped before `data` is; operations that
/// produce new tensors (arithmetic, `cat`, `to_kind`) are safe to keep.
pub unsafe fn borrow_tensor<T: bytemuck::Pod>(data: &[T], shape: &[i64], kind: Kind) -> Tensor {
    assert_eq!(
        shape.iter().product::<i64>() as usize * kind.elt_size_in_bytes(),
        std::mem::size_of_val(data),
        "tensor shape and data size"
    );
    let mut strides = vec![1i64; shape.len()];
    for d in (0..shape.len().saturating_sub(1)).rev() {
        strides[d] = strides[d + 1] * shape[d + 1];
    }
    // SAFETY: the pointer covers `shape` elements of `kind` (asserted above) and the caller
    // keeps `data` alive while the tensor lives; the tensor is never written to.
    unsafe { Tensor::from_blob(data.as_ptr().cast(), shape, &strides, kind, Device::Cpu) }
}

//! The HiGHS calls the `highs` crate does not wrap.

use highs::Model;

/// Fixes `cols` of `model` at 0.
pub(super) fn fix_to_zero(model: &mut Model, cols: &[i32]) -> Result<(), String> {
    if cols.is_empty() {
        return Ok(());
    }
    let zeros = vec![0.0; cols.len()];
    let n = i32::try_from(cols.len()).map_err(|_| "too many columns to fix".to_string())?;
    // SAFETY: the pointer is `model`'s live HiGHS instance; `cols` and `zeros` are arrays of
    // `n` entries that HiGHS only reads, and every index is a column of the model.
    let status = unsafe {
        highs_sys::Highs_changeColsBoundsBySet(
            model.as_mut_ptr(),
            n,
            cols.as_ptr(),
            zeros.as_ptr(),
            zeros.as_ptr(),
        )
    };
    match status {
        0 => Ok(()),
        _ => Err(format!(
            "HiGHS refused to fix {n} columns (status {status})"
        )),
    }
}

/// The MILP's dual bound, where HiGHS has one.
pub(super) fn mip_dual_bound(solved: &highs::SolvedModel) -> Option<f64> {
    let name = c"mip_dual_bound";
    let mut value = f64::NAN;
    // SAFETY: the pointer is the live HiGHS instance of `solved`, the name a valid C string
    // and `value` a valid f64 to write; the call only reads the solver's info table.
    let status =
        unsafe { highs_sys::Highs_getDoubleInfoValue(solved.as_ptr(), name.as_ptr(), &mut value) };
    (status == 0 && value.is_finite()).then_some(value)
}

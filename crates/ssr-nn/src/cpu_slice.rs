//! The one check every CPU kernel of this crate makes of its inputs.

use candle_core::{CpuStorage, Layout};

/// The values of a contiguous f32 tensor on the CPU, or an error naming
/// the op and the input (`what`) that is not one.
pub(crate) fn contiguous_f32<'a>(
    s: &'a CpuStorage,
    l: &Layout,
    op: &str,
    what: &str,
) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => Err(candle_core::Error::Msg(format!(
            "{op}: the {what} must be a contiguous f32 tensor"
        ))),
    }
}

//! Number formatting shared by the file writers and the messages of the validators.

/// Formats a number so that it reads back exactly: plain decimals in the usual range,
/// exponent notation outside it.
pub(crate) fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

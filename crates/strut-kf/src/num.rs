//! The one `f64` → scalar conversion of the crate: the constants of the math (`0.5`, `2π`,
//! configuration values) written once as `f64` and used in `f32` or `f64` filters.

use nalgebra::RealField;

/// `v` in the scalar `T` (`f32` or `f64`; rounded to nearest for `f32`).
#[inline]
pub(crate) fn c<T: RealField + Copy>(v: f64) -> T {
    nalgebra::convert(v)
}

/// `√x` in `f64` through nalgebra's trait, so that it works with `std` and with `libm` alike.
#[inline]
pub(crate) fn sqrt(x: f64) -> f64 {
    <f64 as nalgebra::ComplexField>::sqrt(x)
}

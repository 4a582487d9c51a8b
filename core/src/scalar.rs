//! The floating-point types the library runs in: `f32` and `f64`.
//!
//! Everything is generic over [`Real`], so the same filter runs in `f64` on a
//! host and in `f32` on a Cortex-M4F/M7 with a single-precision FPU.

use nalgebra::RealField;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A real scalar the library computes in (`f32` or `f64`).
///
/// Sealed: the random-number and tolerance helpers below are defined for the
/// two IEEE types only.
pub trait Real: RealField + Copy + sealed::Sealed + crate::fastmath::FastMath {
    /// Machine epsilon of the type.
    const EPSILON: Self;
    /// Converts an `f64` constant (parameters, tolerances) into this type.
    fn of(x: f64) -> Self;
    /// Converts to `f64` (for reports and comparisons).
    fn to_f64(self) -> f64;
    /// A uniform sample in the open interval (0, 1) from 64 random bits.
    ///
    /// Uses only as many bits as the mantissa holds so the result is never 0
    /// (Box-Muller takes its logarithm) and never 1.
    fn unit_open(bits: u64) -> Self;
    /// `(sin x, cos x)` as the library computes them: f64 through nalgebra
    /// (std or libm); f32 through a single-precision kernel (`trig`), since
    /// libm's f32 sine and cosine run in software doubles on an FPU without
    /// them.
    fn sincos(self) -> (Self, Self);
    /// `self as u16` (saturating; NaN gives 0), converted in this type: by
    /// way of [`Self::to_f64`] an f32 count would take a software double
    /// conversion and two software comparisons on a single-precision FPU.
    fn to_u16(self) -> u16;
}

impl Real for f32 {
    const EPSILON: f32 = f32::EPSILON;
    #[inline]
    fn of(x: f64) -> f32 {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn unit_open(bits: u64) -> f32 {
        // 23 random bits, centred in their cell: (k + 0.5) / 2^23, built as
        // the float 1 + k 2^-23 (no integer-to-float conversion, which does
        // not vectorise), minus 1, plus 2^-24: each step exact.
        let k = (bits >> 41) as u32;
        (f32::from_bits(0x3F80_0000 | k) - 1.0) + 1.0 / 16_777_216.0
    }
    #[inline]
    fn sincos(self) -> (f32, f32) {
        crate::trig::sin_cos(self)
    }
    #[inline]
    fn to_u16(self) -> u16 {
        self as u16
    }
}

impl Real for f64 {
    const EPSILON: f64 = f64::EPSILON;
    #[inline]
    fn of(x: f64) -> f64 {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn unit_open(bits: u64) -> f64 {
        // 52 bits: (k + 0.5) / 2^52, built exactly as for f32.
        let k = bits >> 12;
        (f64::from_bits(0x3FF0_0000_0000_0000 | k) - 1.0) + 1.0 / 9_007_199_254_740_992.0
    }
    #[inline]
    fn sincos(self) -> (f64, f64) {
        nalgebra::ComplexField::sin_cos(self)
    }
    #[inline]
    fn to_u16(self) -> u16 {
        self as u16
    }
}

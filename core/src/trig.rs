//! Sine and cosine in single precision on a single-precision FPU.
//!
//! libm's `sinf` and `cosf` (musl's) evaluate their kernels in f64. A
//! Cortex-M4F has no double-precision unit, so each call runs software
//! doubles: in the firmware those made two thirds of all instructions
//! (`__muldf3` and `__adddf3` called from `sincosf`, measured by tracing
//! QEMU). This kernel stays in f32: Cody-Waite reduction to
//! `r = x - j pi/2`, `|r| <= pi/4`, with pi/2 split in three parts whose
//! products with `j` are exact for `|j| < 2^13`, then Cephes' minimax
//! polynomials for sin and cos on `[-pi/4, pi/4]` (Moshier, Cephes Math
//! Library, `sinf.c`). Only `+`, `*` and a float-to-int conversion, each
//! IEEE-exact, so host and device give the same bits. Beyond `|x| = 8192`
//! (and for NaN or infinity) it hands over to libm.
//!
//! Accuracy against f64, which the tests hold: for `|x| <= 8` (the
//! filter's angles: half rotation angles, joint angles, Box-Muller's
//! `(0, 2 pi)`) within 2 ulp of the result (measured 1.5; libm 0.5), plus
//! 1e-13 absolute next to the zeros of sin and cos away from 0, where the
//! rounding of `j * P3` shows; up to `|x| = 8192` within 1e-7 absolute
//! (measured 8e-8, below one ulp of 1).

// Constants are written as published (P2 exactly, the polynomials as
// Cephes prints them); the compiler rounds them to f32.
#![allow(clippy::excessive_precision)]

/// pi/2 = P1 + P2 + P3; P1 and P2 have few enough significant bits that
/// `j * P1` and `j * P2` are exact in f32 for `|j| < 2^13`.
const P1: f32 = 1.570_312_5;
const P2: f32 = 4.837_512_969_970_703_125e-4;
const P3: f32 = 7.549_789_954_891_882e-8;
const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
/// Where the three-part reduction stops being exact.
const LIMIT: f32 = 8192.0;

/// `(sin x, cos x)` in f32 (see the module documentation).
pub fn sin_cos(x: f32) -> (f32, f32) {
    if !(x.abs() <= LIMIT) {
        return (libm::sinf(x), libm::cosf(x));
    }
    // Nearest quadrant, rounding half away from zero.
    let j = (x * FRAC_2_PI + if x < 0.0 { -0.5 } else { 0.5 }) as i32;
    let jf = j as f32;
    let r = ((x - jf * P1) - jf * P2) - jf * P3;
    let z = r * r;
    let s = ((-1.951_529_589_1e-4 * z + 8.332_160_873_6e-3) * z - 1.666_665_461_1e-1) * z * r + r;
    let c = ((2.443_315_711_809_948e-5 * z - 1.388_731_625_493_765e-3) * z + 4.166_664_568_298_827e-2) * z * z
        - 0.5 * z
        + 1.0;
    match j & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One unit in the last place of an f32 near `y` (the spacing at |y|).
    fn ulp(y: f64) -> f64 {
        let y = (y.abs() as f32).max(f32::MIN_POSITIVE);
        (f32::from_bits(y.to_bits() + 1) - y) as f64
    }

    /// f32 inputs on fine grids and either side of the multiples of pi/4,
    /// against f64 sine and cosine of the same (exact) input.
    #[test]
    fn close_to_f64() {
        let mut compared = 0;
        let mut check = |x: f32| {
            let (s, c) = sin_cos(x);
            let (ts, tc) = (x as f64).sin_cos();
            for (got, want) in [(s, ts), (c, tc)] {
                let e = (got as f64 - want).abs();
                if x.abs() <= 8.0 {
                    assert!(e <= 2.0 * ulp(want) + 1e-13, "x = {x}: {got} vs {want} ({} ulp)", e / ulp(want));
                } else {
                    assert!(e <= 1e-7, "x = {x}: {got} vs {want}");
                }
                compared += 1;
            }
        };
        for i in -200_000..=200_000 {
            check(i as f32 * 1e-4); // [-20, 20]
        }
        for i in -20_480..=20_480 {
            check(i as f32 * 0.4); // out to the reduction's limit
        }
        for k in -10_000..=10_000 {
            let x = (k as f64 * core::f64::consts::FRAC_PI_4) as f32;
            // x and its two f32 neighbours (the next one up and down in magnitude).
            for y in [x, f32::from_bits(x.to_bits() + 1), f32::from_bits(x.to_bits().saturating_sub(1))] {
                check(y);
            }
        }
        assert!(compared > 800_000);
    }

    #[test]
    fn tiny_and_large_inputs() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(1e-30);
        assert_eq!((s, c), (1e-30, 1.0));
        // Past the limit libm answers; NaN stays NaN.
        assert_eq!(sin_cos(1e6), (libm::sinf(1e6), libm::cosf(1e6)));
        assert!(sin_cos(f32::NAN).0.is_nan() && sin_cos(f32::INFINITY).1.is_nan());
    }
}

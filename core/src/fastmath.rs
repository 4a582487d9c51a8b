//! Transcendental functions for the filter's per-particle work: `exp`,
//! `ln`, `sin`/`cos` and `atan2`, branch-free so that a loop over a block of
//! particles vectorises, and built from `+`, `*`, `/`, `sqrt` and integer
//! bit operations only, each IEEE-exact, so a host (any SIMD width) and a
//! Cortex-M compute the same bits.
//!
//! They replace libm in the hot loops (libm's `exp`, `sincos` and `atan` were
//! 30% of a step; its calls do not vectorise). Accuracy, held by the tests
//! against libm: `exp` and `ln` within 4 ulp, `sin_cos` within 4 ulp plus
//! 1e-15 (f64) / 1e-7 (f32) absolute for `|x| <= 1e5`, `atan2` within 4 ulp
//! plus 1e-16 / 1e-7 absolute. The likelihood needs far less: a weight off by
//! 1e-12 relative changes nothing a resampling step can see.
//!
//! Ranges: `exp` clamps its argument to about [-708, 709] (f64) or
//! [-87, 88] (f32), i.e. returns the smallest normal number for anything
//! below (a weight of e^-708 is zero for the filter) and never infinity;
//! `ln` expects a positive normal number; `sin_cos` reduces by pi/2 in three
//! parts, accurate for `|x| <= 1e5` (f64) or `8192` (f32), and is for the
//! filter's angles (joint errors, half rotation angles, Box-Muller's
//! angle), which are far smaller.

// Constants are written with all their digits; the compiler rounds them.
#![allow(clippy::excessive_precision, clippy::unreadable_literal)]

use crate::filter::lanes::{per_lane, splat, Mask, V};

/// The kernels on a lane vector (see the module documentation).
pub trait LaneMath: Copy {
    /// `e^x` per lane.
    fn exp(self) -> Self;
    /// `ln x` per lane, for positive normal `x`.
    fn ln(self) -> Self;
    /// `(sin x, cos x)` per lane.
    fn sin_cos(self) -> (Self, Self);
    /// [`Self::sin_cos`], the same bits, for arguments that are almost
    /// always within `pi/4` (joint errors, half the angle of a walk step):
    /// there the range reduction is the identity (`r = x`, quadrant 0), so
    /// when every lane is inside it is skipped; else the full path runs.
    fn sin_cos_small(self) -> (Self, Self);
    /// `atan2(self, x)` per lane, in `[-pi, pi]`.
    fn atan2(self, x: Self) -> Self;
}

/// The kernels for one floating-point type: on lane vectors (`lane_*`), and
/// one value at a time (the lane kernels on a broadcast value; for the few
/// scalar uses).
pub trait FastMath: Copy {
    /// `e^x` per lane.
    fn lane_exp(x: V<Self>) -> V<Self>;
    /// `ln x` per lane.
    fn lane_ln(x: V<Self>) -> V<Self>;
    /// `(sin x, cos x)` per lane.
    fn lane_sin_cos(x: V<Self>) -> (V<Self>, V<Self>);
    /// `(sin x, cos x)` per lane, skipping the range reduction when every
    /// lane is within `pi/4` (see [`LaneMath::sin_cos_small`]).
    fn lane_sin_cos_small(x: V<Self>) -> (V<Self>, V<Self>);
    /// `atan2(y, x)` per lane.
    fn lane_atan2(y: V<Self>, x: V<Self>) -> V<Self>;
    /// Square roots per lane, correctly rounded. With `std` this is the
    /// compiler's square root, which vectorises; without, libm's, which on
    /// x86 is an inline `sqrtsd` per value, and in f32 on a hard-float ARM
    /// the FPU's `vsqrt.f32` (the same bits every way).
    fn lane_sqrt(x: V<Self>) -> V<Self>;
    /// `e^x` (see the module documentation for the range).
    fn fast_exp(self) -> Self;
    /// `ln x` for positive normal `x`.
    fn fast_ln(self) -> Self;
    /// `(sin x, cos x)`.
    fn fast_sin_cos(self) -> (Self, Self);
    /// `atan2(self, x)` in `[-pi, pi]`.
    fn fast_atan2(self, x: Self) -> Self;
}

impl<T: FastMath> LaneMath for V<T> {
    #[inline(always)]
    fn exp(self) -> Self {
        T::lane_exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        T::lane_ln(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        T::lane_sin_cos(self)
    }
    #[inline(always)]
    fn sin_cos_small(self) -> (Self, Self) {
        T::lane_sin_cos_small(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        T::lane_atan2(self, x)
    }
}

macro_rules! fast_math {
    ($t:ty, $bits:ty, $root:path, $mant:expr, $bias:expr, $lo:expr, $hi:expr, $pio2:expr, $exp_terms:expr, $log_poly:expr, $sin_poly:expr, $cos_poly:expr, $atan_poly:expr) => {
        impl FastMath for $t {
            #[inline(always)]
            fn lane_exp(this: V<$t>) -> V<$t> {
                                // e^x = 2^n e^r, n = round(x / ln 2), |r| <= ln2 / 2; e^r by its
                // Taylor series (Horner). n is rounded by adding 1.5 * 2^mant,
                // which leaves n in the low bits of the sum.
                const MAGIC: $t = 1.5 * ((1u64 << $mant) as $t);
                const LN2_HI: $t = 0.693145751953125;
                const LN2_LO: $t = 1.42860682030941723212e-6;
                // 1/k!, computed at compile time.
                const C: [$t; $exp_terms + 1] = {
                    let mut c = [1.0; $exp_terms + 1];
                    let mut k = 1;
                    while k <= $exp_terms {
                        c[k] = c[k - 1] / k as $t;
                        k += 1;
                    }
                    c
                };
                let x = this.max(splat($lo)).min(splat($hi));
                let y = x * (core::f64::consts::LOG2_E as $t) + MAGIC;
                let n = y - MAGIC;
                let r = (x - n * LN2_HI) - n * LN2_LO;
                let mut p = splat(C[$exp_terms]);
                let mut k = $exp_terms;
                while k > 0 {
                    k -= 1;
                    p = p * r + C[k];
                }
                // 2^n: n's bits plus the bias, shifted into the exponent field.
                p * per_lane!(|l| <$t>::from_bits((y.0[l].to_bits().wrapping_add($bias)) << $mant))
            }

            #[inline(always)]
            fn lane_ln(this: V<$t>) -> V<$t> {
                // x = 2^e m, m in [sqrt(1/2), sqrt(2)); ln m = 2 atanh(s) =
                // 2 s (1 + w P(w)), s = (m - 1) / (m + 1), w = s^2 <= 0.0295,
                // P a near-minimax polynomial.
                const MANT_MASK: $bits = (1 << $mant) - 1;
                const ONE_BITS: $bits = ($bias as $bits) << $mant;
                const MAGIC: $t = 1.5 * ((1u64 << $mant) as $t);
                let m = per_lane!(|l| <$t>::from_bits((this.0[l].to_bits() & MANT_MASK) | ONE_BITS));
                // The exponent as a float without an int-to-float
                // conversion: MAGIC's low bits hold it.
                let e = per_lane!(|l| <$t>::from_bits(MAGIC.to_bits() + (this.0[l].to_bits() >> $mant)));
                let big = splat(core::f64::consts::SQRT_2 as $t).lt(m);
                let m = V::select(big, m * 0.5, m);
                let e = V::select(big, e + 1.0, e) - (MAGIC + $bias as $t);
                let s = (m - 1.0) / (m + 1.0);
                let w = s * s;
                let ln_m = s * 2.0 * (w * estrin(&$log_poly, w) + 1.0);
                e * (core::f64::consts::LN_2 as $t) + ln_m
            }

            #[inline(always)]
            fn lane_sin_cos(this: V<$t>) -> (V<$t>, V<$t>) {
                // r = x - j pi/2 with pi/2 in three parts (Cody-Waite), then
                // on |r| <= pi/4, z = r^2: sin r = r + r z S(z), cos r = 1 -
                // z/2 + z^2 C(z), S and C near-minimax polynomials; and the
                // quadrant j mod 4.
                const MAGIC: $t = 1.5 * ((1u64 << $mant) as $t);
                const P: [$t; 3] = $pio2;
                let y = this * (core::f64::consts::FRAC_2_PI as $t) + MAGIC;
                let j = y - MAGIC;
                let r = ((this - j * P[0]) - j * P[1]) - j * P[2];
                let (s, c) = reduced_sin_cos(r, &$sin_poly, &$cos_poly);
                // Quadrant j: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s).
                let q = per_lane!(|l| y.0[l].to_bits() & 3).0;
                let odd = Mask(per_lane!(|l| if q[l] & 1 != 0 { 1.0 } else { 0.0 }));
                let neg_s = Mask(per_lane!(|l| if q[l] & 2 != 0 { 1.0 } else { 0.0 }));
                let neg_c = Mask(per_lane!(|l| if (q[l] + 1) & 2 != 0 { 1.0 } else { 0.0 }));
                let (sv, cv) = (V::select(odd, c, s), V::select(odd, s, c));
                (V::select(neg_s, -sv, sv), V::select(neg_c, -cv, cv))
            }

            #[inline(always)]
            fn lane_sin_cos_small(this: V<$t>) -> (V<$t>, V<$t>) {
                // Below 0.785 < pi/4, x 2/pi rounds to j = 0: then r = x - 0
                // p1 - 0 p2 - 0 p3 = x exactly and the quadrant is 0, so
                // `lane_sin_cos` is its reduced-range evaluation of x: the
                // same bits. NaN fails the test and takes the full path.
                if this.abs().lt(splat(0.785)).all() {
                    reduced_sin_cos(this, &$sin_poly, &$cos_poly)
                } else {
                    Self::lane_sin_cos(this)
                }
            }

            #[inline(always)]
            fn lane_atan2(this: V<$t>, x: V<$t>) -> V<$t> {
                // t = min/max in [0, 1]; above tan(pi/8), atan t = pi/4 +
                // atan((t - 1)/(t + 1)), so one division gives |t'| <=
                // tan(pi/8) either way; then atan t' = t' + t' z P(z), z =
                // t'^2, P a near-minimax polynomial (Chebyshev fit) in
                // Estrin's scheme (a short dependency chain: the old
                // argument halvings were three divisions and two square
                // roots in a row); unfold the octant.
                const TAN_PI_8: $t = 0.41421356237309504880;
                let y = this;
                let (ax, ay) = (x.abs(), y.abs());
                let swap = ax.lt(ay);
                let (n, d) = (V::select(swap, ax, ay), V::select(swap, ay, ax));
                let zero = splat(0.0);
                let big = (d * TAN_PI_8).lt(n);
                let (num, den) = (V::select(big, n - d, n), V::select(big, n + d, d));
                let positive = zero.lt(den);
                let t = V::select(positive, num / V::select(positive, den, splat(1.0)), zero);
                let z = t * t;
                let a = t + t * z * estrin(&$atan_poly, z);
                let a = V::select(big, a + (core::f64::consts::FRAC_PI_4 as $t), a);
                let a = V::select(swap, splat(core::f64::consts::FRAC_PI_2 as $t) - a, a);
                let a = V::select(x.lt(zero), splat(core::f64::consts::PI as $t) - a, a);
                let neg = Mask(per_lane!(|l| if y.0[l].is_sign_negative() { 1.0 } else { 0.0 }));
                V::select(neg, -a, a)
            }

            #[inline(always)]
            fn lane_sqrt(x: V<$t>) -> V<$t> {
                #[cfg(feature = "std")]
                let root = per_lane!(|l| x.0[l].sqrt());
                #[cfg(not(feature = "std"))]
                let root = per_lane!(|l| $root(x.0[l]));
                root
            }

            #[inline(always)]
            fn fast_exp(self) -> $t {
                Self::lane_exp(splat(self)).0[0]
            }
            #[inline(always)]
            fn fast_ln(self) -> $t {
                Self::lane_ln(splat(self)).0[0]
            }
            #[inline(always)]
            fn fast_sin_cos(self) -> ($t, $t) {
                let (s, c) = Self::lane_sin_cos(splat(self));
                (s.0[0], c.0[0])
            }
            #[inline(always)]
            fn fast_atan2(self, x: $t) -> $t {
                Self::lane_atan2(splat(self), splat(x)).0[0]
            }
        }
    };
}

// The polynomials are near-minimax fits (mpmath `chebyfit`) on the reduced
// ranges, their errors there (times the factors they enter with):
// f64: fdlibm's pi/2 split (33-bit parts: j p1 and j p2 exact for
// |j| < 2^20); 13 Taylor terms of e^r (|r| <= 0.347: remainder 2e-17); ln's
// P of degree 6 on w <= 0.0295 (2e-18); sin's S and cos's C of degree 5 on
// z <= (pi/4)^2 (1e-17, 5e-19); atan's P of degree 9 on z <= tan^2(pi/8)
// (of (atan(sqrt z)/sqrt z - 1)/z; 6e-17 in the angle).
fast_math!(f64, u64, nalgebra::ComplexField::sqrt, 52, 1023, -708.0, 709.0,
    [1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21],
    13,
    [0.33333333333333348431, 0.19999999999949752245, 0.14285714312987742461, 0.11111105567397539928, 0.090914445626308610401,
     0.076658608002780206343, 0.073082248425217029302],
    [-0.16666666666666664624, 0.0083333333333309484855, -0.00019841269836758574323, 2.7557316102552440119e-6,
     -2.5051131845003624417e-8, 1.5918129294866608667e-10],
    [0.041666666666666665389, -0.0013888888888887397237, 0.000024801587298765687927, -2.7557317271729792882e-7,
     2.0876146268403197893e-9, -1.1382632425521718005e-11],
    [-0.3333333333333324625, 0.1999999999989840813, -0.14285714266096617917, 0.11111109636534361442, -0.090908525571760493567,
     0.07691055158393149258, -0.066496136952916693446, 0.057363321659076425088, -0.0448333462227288608, 0.022750526993361672084]);
// f32: the split of `trig` (j p1, j p2 exact for |j| < 2^13); 7 terms of
// e^r; ln's P of degree 2 (1e-9); S and C of degree 2 (1e-8, 8e-10);
// atan's P of degree 4 (1e-9).
fast_math!(f32, u32, sqrt_f32, 23, 127, -87.0, 88.0,
    [1.570_312_5, 4.837_512_969_970_703_125e-4, 7.549_789_954_891_882e-8],
    7,
    [0.33333342519787927511, 0.1999439028301099095, 0.14789974695986392355],
    [-0.1666666466231437862, 0.0083327482706297494849, -0.00019587890880412385786],
    [0.041666664659502206772, -0.0013888303035894866037, 0.000024547942085071572513],
    [-0.333333317612, 0.199995404836, -0.14263955598, 0.107437314908, -0.0645192820812]);

/// An f32 square root for builds without `std`, correctly rounded as every
/// square root here: on a hard-float ARM (the Cortex-M4F's FPv4-SP, the
/// M7's FPv5) the FPU's `vsqrt.f32`, one instruction where libm's
/// software routine (which libm uses there, having no ARM path) runs a
/// few dozen integer ones; elsewhere libm's (an inline `sqrtss` on
/// x86-64). IEEE 754 square roots are exact to the rounding, so the bits
/// are libm's either way: the firmware still equals its host twin.
#[cfg(not(feature = "std"))]
#[inline(always)]
#[allow(unsafe_code)]
fn sqrt_f32(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        let bits: u32;
        // The `sreg` register class needs the `vfp2` target feature, which
        // a single-precision FPU does not claim, so the value travels in a
        // core register and `s0` is saved and restored around its use
        // (hence the stack, and no `nostack`). The rounding mode is the
        // reset default, round to nearest, as libm assumes.
        // SAFETY: touches only its operand, `s0` (restored) and the stack
        // below the stack pointer, which it gives back.
        unsafe {
            core::arch::asm!(
                "vpush {{s0}}",
                "vmov s0, {x}",
                "vsqrt.f32 s0, s0",
                "vmov {x}, s0",
                "vpop {{s0}}",
                x = inout(reg) x.to_bits() => bits,
                options(pure, nomem, preserves_flags),
            );
        }
        f32::from_bits(bits)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        nalgebra::ComplexField::sqrt(x)
    }
}

/// `(sin r, cos r)` on the reduced range `|r| <= pi/4`, `z = r^2`: `r +
/// r z S(z)` and `1 - z/2 + z^2 C(z)`, with the sine's and cosine's
/// coefficients `s` and `c` (the evaluation both sine paths share).
#[inline(always)]
fn reduced_sin_cos<T: crate::Real, const NS: usize, const NC: usize>(r: V<T>, s: &[T; NS], c: &[T; NC]) -> (V<T>, V<T>) {
    let z = r * r;
    (r + r * z * estrin(s, z), (splat(T::one()) - z * T::of(0.5)) + z * z * estrin(c, z))
}

/// `c[0] + c[1] z + c[2] z^2 + ...` by Estrin's scheme: pairs `c[2i] +
/// c[2i+1] z`, then pairs of those with `z^2`, and so on; the same
/// operations in the same order on every target. Up to 16 coefficients.
///
/// Written as four fixed levels rather than a loop that halves the count:
/// the compiler cannot count that loop's trips, so it stayed a loop over an
/// array in memory with an index check per term (the profile put 20% of a
/// step in it); here every count is a constant once `N` is known and the
/// polynomial is straight-line code.
#[inline(always)]
fn estrin<T: crate::Real, const N: usize>(c: &[T; N], z: V<T>) -> V<T> {
    const { assert!(N >= 1 && N <= 16, "estrin: 1 to 16 coefficients") };
    let mut t = [splat(T::zero()); 16];
    for (t, c) in t.iter_mut().zip(c) {
        *t = splat(*c);
    }
    let n = estrin_level(&mut t, N, z);
    let z2 = z * z;
    let n = estrin_level(&mut t, n, z2);
    let z4 = z2 * z2;
    let n = estrin_level(&mut t, n, z4);
    let z8 = z4 * z4;
    estrin_level(&mut t, n, z8);
    t[0]
}

/// One level of [`estrin`]: the first `n` terms become `ceil(n / 2)`,
/// `t[i] = t[2i] + t[2i+1] x` and an odd last term carried over. `n` is a
/// constant after inlining, so every `if` below folds away.
#[inline(always)]
fn estrin_level<T: crate::Real>(t: &mut [V<T>; 16], n: usize, x: V<T>) -> usize {
    macro_rules! pair {
        ($i:literal) => {
            if $i < n / 2 {
                t[$i] = t[2 * $i] + t[2 * $i + 1] * x;
            }
        };
    }
    pair!(0);
    pair!(1);
    pair!(2);
    pair!(3);
    pair!(4);
    pair!(5);
    pair!(6);
    pair!(7);
    if n % 2 == 1 {
        // (`get`: no panic path for the firmware's link check.)
        if let Some(&last) = t.get(n - 1) {
            if let Some(slot) = t.get_mut(n / 2) {
                *slot = last;
            }
        }
    }
    n.div_ceil(2)
}

#[cfg(test)]
mod tests {
    use super::FastMath;

    fn ulp_err(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)).abs()
    }

    #[test]
    fn exp_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..200_001 {
            let x = -700.0 + 1409.0 * i as f64 / 200_000.0;
            worst = worst.max(ulp_err(x.fast_exp(), libm::exp(x)));
        }
        assert!(worst <= 4.0, "exp: {worst} ulp");
        for i in 0..20_001 {
            let x = -80.0f32 + 160.0 * i as f32 / 20_000.0;
            let (a, b) = (x.fast_exp(), libm::expf(x));
            assert!(((a - b) / b).abs() <= 4.0 * f32::EPSILON, "expf({x}) {a} vs {b}");
        }
        // Far below the range: tiny, finite, never NaN.
        assert!((-1e30f64).fast_exp() < 1e-300 && (-1e30f64).fast_exp() >= 0.0);
        assert!(1e30f64.fast_exp().is_finite());
    }

    #[test]
    fn ln_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = 1e-300f64;
        while x < 1e300 {
            for m in [1.0, 1.2345, core::f64::consts::SQRT_2 * (1.0 - 1e-9), core::f64::consts::SQRT_2 * (1.0 + 1e-9), 1.9999] {
                let v = x * m;
                worst = worst.max(((v.fast_ln() - libm::log(v)) / f64::EPSILON).abs().min(ulp_err(v.fast_ln(), libm::log(v))));
            }
            x *= 1.7;
        }
        assert!(worst <= 4.0, "ln: {worst} ulp");
        for i in 1..100_000 {
            let u = i as f32 / 100_000.0;
            let (a, b) = (u.fast_ln(), libm::logf(u));
            assert!((a - b).abs() <= 4.0 * f32::EPSILON * b.abs().max(1.0), "lnf({u}) {a} vs {b}");
        }
    }

    #[test]
    fn sin_cos_match_libm() {
        for i in 0..400_001 {
            let x = -1e3 + 2e3 * i as f64 / 400_000.0;
            let (s, c) = x.fast_sin_cos();
            assert!((s - libm::sin(x)).abs() <= 4.0 * f64::EPSILON * libm::sin(x).abs() + 1e-15, "sin {x}");
            assert!((c - libm::cos(x)).abs() <= 4.0 * f64::EPSILON * libm::cos(x).abs() + 1e-15, "cos {x}");
        }
        for x in [1e-300, 1e-8, 0.0, -0.0, 0.5, 1e5] {
            let (s, c) = f64::fast_sin_cos(x);
            assert!((s - libm::sin(x)).abs() <= 1e-15 + 4.0 * f64::EPSILON * x.abs().min(1.0), "sin {x}");
            assert!((c - libm::cos(x)).abs() <= 1e-15, "cos {x}");
        }
        for i in 0..100_001 {
            let x = -8.0f32 + 16.0 * i as f32 / 100_000.0;
            let (s, c) = x.fast_sin_cos();
            let (s64, c64) = (libm::sin(x as f64), libm::cos(x as f64));
            assert!((s as f64 - s64).abs() <= 1e-7, "sinf {x}: {s} vs {s64}");
            assert!((c as f64 - c64).abs() <= 1e-7, "cosf {x}: {c} vs {c64}");
        }
    }

    /// The small-argument path skips the reduction only where it is the
    /// identity: against libm on its range, and bit for bit the general
    /// path's values on any block (all lanes inside, the bound's edges, one
    /// lane outside, NaN, signed zeros), at both precisions.
    #[test]
    fn sin_cos_small_is_sin_cos() {
        use super::LaneMath;
        use crate::filter::lanes::V;
        // Four values, repeated over the block's lanes (4 or 8).
        fn block<T: Copy>(x: [T; 4]) -> V<T> {
            V(core::array::from_fn(|l| x[l % 4]))
        }
        fn same<T: FastMath + Copy + Into<f64>>(x: [T; 4]) {
            let (a, b) = (block(x).sin_cos_small(), block(x).sin_cos());
            for l in 0..4 {
                let bits = |v: T| v.into().to_bits();
                assert_eq!((bits(a.0 .0[l]), bits(a.1 .0[l])), (bits(b.0 .0[l]), bits(b.1 .0[l])), "{:?}", x.map(Into::into));
            }
        }
        let mut u = 0x2545_f491_4f6c_dd1du64;
        let mut next = |scale: f64| {
            u ^= u << 13;
            u ^= u >> 7;
            u ^= u << 17;
            scale * ((u >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
        };
        for _ in 0..20_000 {
            let x = [next(0.785), next(0.785), next(0.05), next(0.785)];
            let (s, c) = block(x).sin_cos_small();
            for l in 0..4 {
                assert!((s.0[l] - libm::sin(x[l])).abs() <= 4.0 * f64::EPSILON * libm::sin(x[l]).abs() + 1e-16, "sin {}", x[l]);
                assert!((c.0[l] - libm::cos(x[l])).abs() <= 4.0 * f64::EPSILON, "cos {}", x[l]);
            }
            same(x);
            same(x.map(|v| v as f32));
            same([x[0], x[1], next(4.0), x[3]]);
            same([x[0] as f32, next(40.0) as f32, x[2] as f32, x[3] as f32]);
        }
        let edge = [0.785f64, -0.785, 0.784_999_999_999, core::f64::consts::FRAC_PI_4];
        same(edge);
        same(edge.map(|v| v as f32));
        same([0.0f64, -0.0, 1e-300, -1e-9]);
        same([0.0f32, -0.0, 1e-30, -1e-9]);
        same([0.1f64, f64::NAN, 0.2, 0.3]);
        same([0.1f32, 0.2, 0.3, f32::NAN]);
    }

    #[test]
    fn atan2_matches_libm() {
        for i in 0..2000 {
            for j in 0..200 {
                let a = core::f64::consts::PI * (i as f64 / 1000.0 - 1.0);
                let r = 1e-3 * 10f64.powf(j as f64 / 25.0);
                let (y, x) = (r * a.sin(), r * a.cos());
                let (got, want) = (y.fast_atan2(x), libm::atan2(y, x));
                assert!((got - want).abs() <= 4.0 * f64::EPSILON * want.abs() + 1e-16, "atan2({y}, {x}) {got} vs {want}");
                let (yf, xf) = (y as f32, x as f32);
                let (gf, wf) = (yf.fast_atan2(xf), libm::atan2(yf as f64, xf as f64));
                assert!((gf as f64 - wf).abs() <= 1e-6, "atan2f({yf}, {xf}) {gf} vs {wf}");
            }
        }
        assert_eq!(0.0f64.fast_atan2(0.0), 0.0);
        assert_eq!(0.0f64.fast_atan2(-1.0), core::f64::consts::PI);
        assert_eq!((-0.0f64).fast_atan2(-1.0), -core::f64::consts::PI);
    }
}

//! Samples from the distributions the filter needs, drawn from a
//! caller-provided [`rand_core::Rng`], so a seed reproduces a run bit for bit.
//!
//! The per-particle draws come from a [`Stream`]: a key taken from the
//! caller's generator once per stage, and SplitMix64's output function
//! applied to `key + counter * golden gamma` (Steele, Lea and Flood, "Fast
//! splittable pseudorandom number generators", OOPSLA 2014). A particle's
//! counters depend only on its index, so its draws are the same whatever
//! block, SIMD width or thread computes them, and a block of particles draws
//! its lanes with one vectorised loop.

use crate::Real;
use rand_core::Rng;

/// A uniform sample in (0, 1).
#[inline]
pub fn unit<T: Real, R: Rng + ?Sized>(rng: &mut R) -> T {
    T::unit_open(rng.next_u64())
}

/// A uniform sample in (-halfwidth, halfwidth) (eq:pf_joint_motion_model, initialisation).
#[inline]
pub fn uniform_symmetric<T: Real, R: Rng + ?Sized>(rng: &mut R, halfwidth: T) -> T {
    let u: T = unit(rng);
    (u + u - T::one()) * halfwidth
}

/// SplitMix64's golden gamma, `2^64 / phi`.
const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (a bijection of `u64` with good avalanche).
#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Draws a particle makes from one stream within one stage, at most.
pub const DRAWS_PER_PARTICLE: u64 = 64;

/// A counter-based random stream (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stream {
    key: u64,
}

impl Stream {
    /// A stream keyed by one draw of `rng`.
    pub fn new<R: Rng + ?Sized>(rng: &mut R) -> Self {
        Self { key: rng.next_u64() }
    }

    /// An independent stream for purpose `tag` (a try, a kind of draw).
    #[inline(always)]
    pub fn fork(self, tag: u64) -> Self {
        Self { key: mix(self.key ^ mix(tag.wrapping_add(1).wrapping_mul(GOLDEN))) }
    }

    /// The 64 bits at `counter`.
    #[inline(always)]
    pub fn bits(self, counter: u64) -> u64 {
        mix(self.key.wrapping_add(counter.wrapping_add(1).wrapping_mul(GOLDEN)))
    }

    /// Uniform in (0, 1): draw `k` of particle `i`.
    #[inline(always)]
    pub fn unit<T: Real>(self, i: usize, k: u64) -> T {
        T::unit_open(self.bits(i as u64 * DRAWS_PER_PARTICLE + k))
    }

    /// Two uniforms in (0, 1) from the 64 bits of draw `k` of particle `i`:
    /// the high 32 bits and the low 32 (at f32, the 23 top bits of each).
    /// One hash for two: the hash is two 64-bit multiplies per lane with no
    /// vector instruction for them, and 32 bits are plenty for a
    /// Box-Muller pair (the smallest radius draw, 2^-53 at f64 and 2^-24
    /// at f32, caps a normal at 8.6 and 5.8 standard deviations).
    #[inline(always)]
    pub fn unit_pair<T: Real>(self, i: usize, k: u64) -> (T, T) {
        let bits = self.bits(i as u64 * DRAWS_PER_PARTICLE + k);
        (T::unit_open(bits & 0xFFFF_FFFF_0000_0000), T::unit_open(bits << 32))
    }
}

/// A standard normal sample (Box-Muller; one of the pair is discarded so the
/// number of draws per sample is fixed, which keeps runs reproducible when a
/// caller changes the order of calls).
#[inline]
pub fn standard_normal<T: Real, R: Rng + ?Sized>(rng: &mut R) -> T {
    let (r, angle): (T, T) = box_muller(rng);
    r * angle.sincos().1
}

/// Box-Muller's radius and angle from two uniform draws: the pair of
/// independent standard normals is `r (cos angle, sin angle)`.
#[inline]
fn box_muller<T: Real, R: Rng + ?Sized>(rng: &mut R) -> (T, T) {
    let u1: T = unit(rng);
    let u2: T = unit(rng);
    ((-(T::one() + T::one()) * u1.ln()).sqrt(), T::two_pi() * u2)
}

/// Fills `out` with standard normal samples, both of each Box-Muller pair
/// used: half the draws and transcendental calls of [`standard_normal`] per
/// sample, for the motion model's many draws per particle. A given `out`
/// length always takes the same number of draws.
#[inline]
pub fn fill_standard_normal<T: Real, R: Rng + ?Sized>(rng: &mut R, out: &mut [T]) {
    for pair in out.chunks_mut(2) {
        let (r, angle): (T, T) = box_muller(rng);
        let (s, c) = angle.sincos();
        pair[0] = r * c;
        if let Some(x) = pair.get_mut(1) {
            *x = r * s;
        }
    }
}

/// A normal sample with the given mean and standard deviation.
#[inline]
pub fn normal<T: Real, R: Rng + ?Sized>(rng: &mut R, mean: T, std: T) -> T {
    mean + std * standard_normal::<T, R>(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn normal_has_unit_variance_and_zero_mean() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let x: f64 = standard_normal(&mut rng);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032 for the variance.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "var {var}");
    }

    #[test]
    fn filled_normals_are_independent_with_unit_variance() {
        // Both halves of each pair: zero mean, unit variance, uncorrelated.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let n = 100_000;
        let (mut s, mut s2, mut sxy) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
        for _ in 0..n {
            let mut z = [0.0f64; 2];
            fill_standard_normal(&mut rng, &mut z);
            for k in 0..2 {
                s[k] += z[k];
                s2[k] += z[k] * z[k];
            }
            sxy += z[0] * z[1];
        }
        let nf = n as f64;
        for k in 0..2 {
            assert!((s[k] / nf).abs() < 0.015, "mean {}", s[k] / nf);
            assert!((s2[k] / nf - 1.0).abs() < 0.02, "var {}", s2[k] / nf);
        }
        assert!((sxy / nf).abs() < 0.015, "correlation {}", sxy / nf);
    }

    #[test]
    fn unit_is_open_interval() {
        assert!(f32::unit_open(0) > 0.0 && f32::unit_open(u64::MAX) < 1.0);
        assert!(f64::unit_open(0) > 0.0 && f64::unit_open(u64::MAX) < 1.0);
    }
}

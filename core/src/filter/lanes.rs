//! Rigid-transform arithmetic on a block of [`L`] particles at once, in
//! structure-of-arrays form: every quantity is an array of `L` values, one
//! per particle, and every operation a loop over the lanes, which the
//! compiler turns into SIMD instructions (SSE2 everywhere; AVX2 where the
//! host build dispatches to it, see [`fastest`]).
//!
//! Rotations are 3x3 matrices here, not quaternions: a matrix applies to a
//! point in 15 flops (a quaternion in about 30), and the many points and
//! edges of a frame are what a particle's evaluation spends its time on.

use super::storage::Particle;
use crate::fastmath::LaneMath;
use crate::se3::Pose;
use crate::Real;

/// Particles per block: 8 where lanes are SIMD (an AVX2 register of f32,
/// two of f64, where 4 filled only half an f32 register: 0.60x the
/// instructions of 4 lanes in f32, 0.88x in f64, docs/speed.md), 4 where
/// they are scalar (the Cortex-M build, where a wider block is only more
/// stack). Sums over particles run in groups of [`GROUP`] lanes whatever
/// `L` is, so the width changes no result: every build, the firmware's
/// too, gives the same bits.
#[cfg(simd_lanes)]
pub const L: usize = 8;
/// Particles per block (see the SIMD build's `L`).
#[cfg(not(simd_lanes))]
pub const L: usize = 4;

/// Lanes per group of a sum over particles: lane `j` of a group adds
/// particles `j, j + GROUP, ...` and the group's lanes are added in order
/// at the end, for any block width `L` (a multiple of it). The order of a
/// floating-point sum is its result, so this is what keeps wider blocks,
/// and the firmware's, bit for bit equal.
pub const GROUP: usize = 4;
const _: () = assert!(L % GROUP == 0);

/// Running sums, one per lane of a [`GROUP`].
pub type Group<T> = [T; GROUP];

/// Adds a block's lanes to the group's running sums: lane `c GROUP + j`
/// onto sum `j`, `c` in order.
#[inline(always)]
pub fn add_to_group<T: Real>(acc: &mut Group<T>, v: &V<T>) {
    for c in v.0.chunks_exact(GROUP) {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += *x;
        }
    }
}

/// A group's sums (or lanes) added in lane order, from zero.
#[inline(always)]
pub fn group_total<T: Real>(acc: &[T]) -> T {
    acc.iter().fold(T::zero(), |a, b| a + *b)
}

/// Adds a block's lanes onto `o`, one group after another, each group's
/// lanes first totalled ([`group_total`]): with `L = GROUP`, `o += ((l0 +
/// l1) + l2) + l3` per block, the order wider blocks keep.
#[inline(always)]
pub fn add_by_groups<T: Real>(o: &mut T, v: &V<T>) {
    for c in v.0.chunks_exact(GROUP) {
        *o += group_total(c);
    }
}

/// The lanes written out, `V([e(0), e(1), ..., e(L - 1)])` for
/// `per_lane!(|l| e(l))`: straight-line code that the compiler packs into
/// SIMD instructions, not a loop. The kernel inlines thousands of lane
/// operations into one function; as four-iteration loops each had to be
/// rotated and fully unrolled by LLVM first, passes whose cost grows with
/// the function's size: 70% of the optimiser's time and minutes per build
/// (lumped-ffi for thumbv7em: 208 s, now 60 s; `-Z time-llvm-passes`).
/// The same operations in the same order, so the same bits.
#[cfg(simd_lanes)]
macro_rules! per_lane {
    (|$l:ident| $e:expr) => {
        $crate::filter::lanes::lanes_of!($l, $e; 0 1 2 3 4 5 6 7)
    };
}
/// [`per_lane!`] where lanes are scalar.
#[cfg(not(simd_lanes))]
macro_rules! per_lane {
    (|$l:ident| $e:expr) => {
        $crate::filter::lanes::lanes_of!($l, $e; 0 1 2 3)
    };
}
/// `V([{ let l = 0; e }, { let l = 1; e }, ...])` for the lane indexes
/// given (exactly `L` of them, or `V`'s array does not type-check).
macro_rules! lanes_of {
    ($l:ident, $e:expr; $($i:literal)*) => {
        $crate::filter::lanes::V([$({
            let $l = $i;
            $e
        },)*])
    };
}
pub(crate) use lanes_of;
pub(crate) use per_lane;

/// One value per lane. Every operation has one arithmetic operation per
/// lane (`per_lane!`), which the compiler packs into a single SIMD
/// instruction (a long body per lane it often does not).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V<T>(pub [T; L]);

/// A per-lane condition, held as 1.0 (true) or 0.0 (false) in a float lane:
/// a `[bool; L]` would be taken apart lane by lane each time it is stored,
/// while float lanes stay in vector registers (compare, then blend).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mask<T>(pub V<T>);

impl<T: Real> Mask<T> {
    /// Every lane `b`.
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        Mask(splat(if b { T::one() } else { T::zero() }))
    }
    /// Lane `l`.
    #[inline(always)]
    pub fn get(&self, l: usize) -> bool {
        self.0.at(l) != T::zero()
    }
    /// Sets lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, b: bool) {
        if l < L {
            self.0 .0[l] = if b { T::one() } else { T::zero() };
        }
    }
    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(&self) -> bool {
        // (Every lane read without a branch: `|`, not `||`.)
        self.0 .0.iter().fold(false, |a, x| a | (*x != T::zero()))
    }
    /// Whether every lane is set.
    #[inline(always)]
    pub fn all(&self) -> bool {
        self.0 .0.iter().fold(true, |a, x| a & (*x != T::zero()))
    }
    /// Per lane `self && o`.
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        Mask(V::select(self, o.0, splat(T::zero())))
    }
    /// Per lane `self || o`.
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        Mask(V::select(self, splat(T::one()), o.0))
    }
}

/// A pass over many blocks of particles, for [`fastest`]: its `run`
/// method must be `#[inline(always)]`.
pub trait Pass {
    /// What the pass returns.
    type Out;
    /// Does the work.
    fn run(self) -> Self::Out;
}

/// Runs `pass` compiled for AVX2 where the processor has it (std builds on
/// x86_64, checked at run time once per call), as it is otherwise (SSE2).
///
/// `run` is inlined into a function with AVX2 enabled, with every
/// `#[inline(always)]` function it calls, so their lane loops become 4-wide
/// instructions. A closure or function that is *not* inlined keeps the
/// baseline code (and pays an AVX-SSE switch on each call), which is why
/// this takes a trait and not a closure (a closure's body is a function of
/// its own, and one this large is not inlined): inside a pass, hand work to
/// `#[inline(always)]` functions or trait methods, not to closures called
/// from several places. No FMA: the same IEEE operations either way, so the
/// same bits on every x86_64.
#[allow(unsafe_code)]
#[inline(always)]
pub fn fastest<P: Pass>(pass: P) -> P::Out {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<P: Pass>(pass: P) -> P::Out {
            pass.run()
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2.
            return unsafe { avx2(pass) };
        }
    }
    pass.run()
}

/// `[x, y, z]`, one per lane.
pub type Points<T> = [V<T>; 3];

/// A lane array with every entry `x`.
#[inline(always)]
pub fn splat<T: Copy>(x: T) -> V<T> {
    V([x; L])
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $atr:ident, $af:ident) => {
        impl<T: Real> core::ops::$tr for V<T> {
            type Output = V<T>;
            #[inline(always)]
            fn $f(self, o: V<T>) -> V<T> {
                crate::flops::add(L);
                per_lane!(|l| self.0[l] $op o.0[l])
            }
        }
        impl<T: Real> core::ops::$tr<T> for V<T> {
            type Output = V<T>;
            #[inline(always)]
            fn $f(self, o: T) -> V<T> {
                crate::flops::add(L);
                per_lane!(|l| self.0[l] $op o)
            }
        }
        impl<T: Real> core::ops::$atr for V<T> {
            #[inline(always)]
            fn $af(&mut self, o: V<T>) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);
lane_op!(Mul, mul, *, MulAssign, mul_assign);
lane_op!(Div, div, /, DivAssign, div_assign);

impl<T: Real> core::ops::Neg for V<T> {
    type Output = V<T>;
    #[inline(always)]
    fn neg(self) -> V<T> {
        crate::flops::add(L);
        per_lane!(|l| -self.0[l])
    }
}

impl<T: Real> V<T> {
    /// Lane `l` (the last lane beyond the end).
    #[inline(always)]
    pub fn at(&self, l: usize) -> T {
        self.0[l.min(L - 1)]
    }
    /// Square roots.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        crate::flops::add(L);
        T::lane_sqrt(self)
    }
    /// Absolute values.
    #[inline(always)]
    pub fn abs(self) -> Self {
        per_lane!(|l| self.0[l].abs())
    }
    /// `self < o`, per lane.
    #[inline(always)]
    pub fn lt(self, o: Self) -> Mask<T> {
        Mask(per_lane!(|l| if self.0[l] < o.0[l] { T::one() } else { T::zero() }))
    }
    /// `self <= o`, per lane.
    #[inline(always)]
    pub fn le(self, o: Self) -> Mask<T> {
        Mask(per_lane!(|l| if self.0[l] <= o.0[l] { T::one() } else { T::zero() }))
    }
    /// Whether each lane is finite.
    #[inline(always)]
    pub fn finite(self) -> Mask<T> {
        Mask(per_lane!(|l| if self.0[l].is_finite() { T::one() } else { T::zero() }))
    }
    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub fn select(m: Mask<T>, a: Self, b: Self) -> Self {
        per_lane!(|l| if m.0 .0[l] != T::zero() { a.0[l] } else { b.0[l] })
    }
    /// The smaller per lane (`o` where `self` is NaN).
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        Self::select(self.lt(o), self, o)
    }
    /// The larger per lane.
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        Self::select(o.lt(self), self, o)
    }
}

/// What [`for_lanes`] hands each chunk of lanes to (a trait, not a
/// closure, so that it is inlined into [`fastest`]'s AVX2 code).
trait Chunks<T> {
    fn add(&mut self, v: V<T>, used: Mask<T>);
}

/// Calls `f.add` with `x_i + a y_i` (`plus = Some((y, a))`, else `x_i`) for
/// lanes `i = k L .. k L + L`, `k` = 0, 1, ..., and a mask of the lanes in
/// range: full chunks as fixed-size arrays (so each lane loop is one SIMD
/// operation), then the tail once. With `y`, `i` runs to the shorter
/// length. Never `0 * y_i`, which would be NaN for a weight of `-inf`.
#[inline(always)]
fn for_lanes<T: Real>(x: &[T], plus: Option<(&[T], T)>, f: &mut impl Chunks<T>) {
    let n = plus.map_or(x.len(), |(y, _)| x.len().min(y.len()));
    let (x, y) = (x.get(..n).unwrap_or(&[]), plus.map(|(y, a)| (y.get(..n).unwrap_or(&[]), a)));
    let all = Mask::splat(true);
    let mut xs = x.chunks_exact(L);
    let mut at = 0;
    for c in xs.by_ref() {
        let Ok(c) = <&[T; L]>::try_from(c) else { continue };
        let mut v = V(*c);
        if let Some((y, a)) = y {
            if let Some(Ok(d)) = y.get(at..at + L).map(<&[T; L]>::try_from) {
                v += V(*d) * a;
            }
        }
        f.add(v, all);
        at += L;
    }
    let rest = xs.remainder();
    if !rest.is_empty() {
        let (mut v, mut used) = (splat(T::zero()), Mask::splat(false));
        for (l, x) in rest.iter().enumerate() {
            let yl = y.and_then(|(y, a)| y.get(at + l).map(|y| a * *y)).unwrap_or_else(T::zero);
            v.0[l] = *x + yl;
            used.set(l, true);
        }
        f.add(v, used);
    }
}

/// A pass over `x_i + a y_i`, for [`fastest`].
struct OverLanes<'a, T, F> {
    x: &'a [T],
    plus: Option<(&'a [T], T)>,
    fold: F,
}

impl<T: Real, F: Chunks<T>> Pass for OverLanes<'_, T, F> {
    type Out = F;
    #[inline(always)]
    fn run(mut self) -> F {
        for_lanes(self.x, self.plus, &mut self.fold);
        self.fold
    }
}

/// The running maximum of [`max_of`].
struct Max<T>(V<T>);

impl<T: Real> Chunks<T> for Max<T> {
    #[inline(always)]
    fn add(&mut self, v: V<T>, used: Mask<T>) {
        let low = -T::of(f64::INFINITY);
        self.0 = self.0.max(V::select(used, v, splat(low)));
    }
}

/// The largest `x_i + a y_i` (`plus = Some((y, a))`, else `x_i`; `i` up to
/// the shorter length; `-inf` when empty).
#[inline]
pub fn max_of<T: Real>(x: &[T], plus: Option<(&[T], T)>) -> T {
    let low = -T::of(f64::INFINITY);
    let m = fastest(OverLanes { x, plus, fold: Max(splat(low)) }).0;
    m.0.iter().fold(low, |a, b| if *b > a { *b } else { a })
}

/// The running sums of [`exp_sums`].
struct ExpSums<T> {
    shift: T,
    s: Group<T>,
    s2: Group<T>,
}

impl<T: Real> Chunks<T> for ExpSums<T> {
    #[inline(always)]
    fn add(&mut self, v: V<T>, used: Mask<T>) {
        let w = V::select(used, (v - self.shift).exp(), splat(T::zero()));
        add_to_group(&mut self.s, &w);
        add_to_group(&mut self.s2, &(w * w));
    }
}

/// `(sum_i w_i, sum_i w_i^2)` with `w_i = e^(x_i + a y_i - shift)` (see
/// `for_lanes`), summed in [`GROUP`]s: vectorised, and the same bits on
/// every target (whatever its `L`) and for any thread count (this runs on
/// the calling thread).
#[inline]
pub fn exp_sums<T: Real>(x: &[T], plus: Option<(&[T], T)>, shift: T) -> (T, T) {
    let z = [T::zero(); GROUP];
    let sums = fastest(OverLanes { x, plus, fold: ExpSums { shift, s: z, s2: z } });
    (group_total(&sums.s), group_total(&sums.s2))
}

/// `e^(x_i - shift)` for `i` in `at..at + L` of `x` (0 beyond its end).
#[inline(always)]
pub fn exp_chunk<T: Real>(x: &[T], at: usize, shift: T) -> V<T> {
    let mut v = splat(shift);
    let mut used = Mask::splat(false);
    for (l, x) in x.iter().skip(at).take(L).enumerate() {
        v.0[l] = *x;
        used.set(l, true);
    }
    V::select(used, (v - shift).exp(), splat(T::zero()))
}

/// `a || b`, per lane.
#[inline(always)]
pub fn or<T: Real>(a: Mask<T>, b: Mask<T>) -> Mask<T> {
    a.or(b)
}

/// `a && b`, per lane.
#[inline(always)]
pub fn and<T: Real>(a: Mask<T>, b: Mask<T>) -> Mask<T> {
    a.and(b)
}

/// `v + 2 w (u x v) + 2 u x (u x v)`: the rotation of `v` by the unit
/// quaternion `(w, u)`, lane by lane.
#[inline(always)]
pub fn quat_rotate<T: Real>(q: &[V<T>; 4], v: &Points<T>) -> Points<T> {
    let two = T::one() + T::one();
    let [w, x, y, z] = *q;
    let [vx, vy, vz] = *v;
    let (cx, cy, cz) = ((y * vz - z * vy) * two, (z * vx - x * vz) * two, (x * vy - y * vx) * two);
    [vx + w * cx + (y * cz - z * cy), vy + w * cy + (z * cx - x * cz), vz + w * cz + (x * cy - y * cx)]
}

/// The quaternion product `a b` (`(w, x, y, z)`), lane by lane.
#[inline(always)]
pub fn quat_mul<T: Real>(a: &[V<T>; 4], b: &[V<T>; 4]) -> [V<T>; 4] {
    let [w1, x1, y1, z1] = *a;
    let [w2, x2, y2, z2] = *b;
    [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]
}

/// One rigid transform, the same for every lane: `x -> r x + t`, `r` row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid<T> {
    /// Rotation, row-major.
    pub r: [T; 9],
    /// Translation.
    pub t: [T; 3],
}

impl<T: Real> Rigid<T> {
    /// The transform of a pose.
    pub fn of(p: &Pose<T>) -> Self {
        let m = p.rotation.to_rotation_matrix();
        let m = m.matrix();
        let v = p.translation.vector;
        Self {
            r: [m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 0)], m[(1, 1)], m[(1, 2)], m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            t: [v.x, v.y, v.z],
        }
    }

    /// `self * o`.
    pub fn then(&self, o: &Rigid<T>) -> Self {
        let (a, b) = (&self.r, &o.r);
        let mut r = [T::zero(); 9];
        for i in 0..3 {
            for j in 0..3 {
                r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
            }
        }
        Self { r, t: self.apply(&o.t) }
    }

    /// `self x`.
    pub fn apply(&self, x: &[T; 3]) -> [T; 3] {
        let r = &self.r;
        [
            r[0] * x[0] + r[1] * x[1] + r[2] * x[2] + self.t[0],
            r[3] * x[0] + r[4] * x[1] + r[5] * x[2] + self.t[1],
            r[6] * x[0] + r[7] * x[1] + r[8] * x[2] + self.t[2],
        ]
    }

    /// `self.r d` (a direction).
    pub fn rotate(&self, d: &[T; 3]) -> [T; 3] {
        let r = &self.r;
        [
            r[0] * d[0] + r[1] * d[1] + r[2] * d[2],
            r[3] * d[0] + r[4] * d[1] + r[5] * d[2],
            r[6] * d[0] + r[7] * d[1] + r[8] * d[2],
        ]
    }
}

/// A constant transform applied to every lane's points, the common cases
/// of a camera rig cheap: the identity (the rig's own camera) and a pure
/// shift (the other camera of a parallel stereo pair).
#[derive(Debug, Clone, Copy)]
pub enum Constant<T> {
    /// Leaves points as they are.
    Identity,
    /// Adds a translation.
    Shift([T; 3]),
    /// Any other rigid transform.
    General(Rigid<T>),
}

impl<T: Real> Constant<T> {
    /// `r`, recognising the identity rotation (exactly) and a zero shift.
    #[inline(always)]
    pub fn of(r: &Rigid<T>) -> Self {
        let (o, z) = (T::one(), T::zero());
        if r.r != [o, z, z, z, o, z, z, z, o] {
            Constant::General(*r)
        } else if r.t == [z; 3] {
            Constant::Identity
        } else {
            Constant::Shift(r.t)
        }
    }
    /// The transform of every lane's point.
    #[inline(always)]
    pub fn point(&self, p: &Points<T>) -> Points<T> {
        match self {
            Constant::Identity => *p,
            Constant::Shift(t) => [p[0] + t[0], p[1] + t[1], p[2] + t[2]],
            Constant::General(r) => Poses::splat(r).apply_each(p),
        }
    }
    /// The rotation of every lane's direction.
    #[inline(always)]
    pub fn direction(&self, d: &Points<T>) -> Points<T> {
        match self {
            Constant::Identity | Constant::Shift(_) => *d,
            Constant::General(r) => Poses::splat(r).rotate_each(d),
        }
    }
}

/// Whether a lane operation is one SIMD instruction for all lanes (x86,
/// Arm64), not one scalar instruction per lane (the Cortex-M build): what
/// pays differs between the two (see `kernel::PIXEL_BOXES`,
/// `kernel::greedy_credit`, `Poses::literal`).
///
/// The same split decides inlining: with SIMD lanes the pass's functions
/// are `inline(always)` (they must be, to be compiled for AVX2 inside
/// [`fastest`]); without, `kernel::evaluate_in` and
/// `update::first_candidate` are `inline(never)`. Inlined into the
/// weighing pass, their scalar lanes' spills made one stack frame of about
/// 11 KiB, mostly beyond the 1020-byte offset `vldr` reaches, and a tenth
/// of the Cortex-M4F's instructions were `add.w rX, sp, #imm` computing
/// the addresses; a frame of its own each brings the data within reach
/// (frames 3-6 at N = 256: stationary 5.06M -> 4.67M instructions a frame,
/// ECM 11.9M -> 10.8M; the same operations, so the same bits; docs/speed.md).
/// Both this constant and those attributes read the `simd_lanes` cfg set
/// by the core's build script (an attribute cannot read a constant).
/// The smaller callees then tempt the inliner to fold `fit::estimate_fit` and
/// `Model::noise_proposal` (once per frame) into `step`, whose frame would
/// grow by 7 KiB: on the device they stay calls. Outlining more
/// (`kernel::associate`, `kernel::features`) saves another 0.5% but stacks
/// their frames on the deepest path (1.4 KiB more RAM).
pub(crate) const SIMD_LANES: bool = cfg!(simd_lanes);

/// One rigid transform per lane.
#[derive(Debug, Clone, Copy)]
pub struct Poses<T> {
    /// Rotation entries, row-major, each one per lane.
    pub r: [V<T>; 9],
    /// Translation entries.
    pub t: [V<T>; 3],
}

impl<T: Real> Poses<T> {
    /// `a` in every lane.
    #[inline(always)]
    pub fn splat(a: &Rigid<T>) -> Self {
        Self { r: a.r.map(splat), t: a.t.map(splat) }
    }

    /// The transforms of unit quaternions `(w, x, y, z)` and translations.
    #[inline(always)]
    pub fn from_quaternions(q: &[V<T>; 4], t: &Points<T>) -> Self {
        let [w, x, y, z] = *q;
        let one = splat(T::one());
        let two = T::one() + T::one();
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let (xy, xz, yz, wx, wy, wz) = (x * y, x * z, y * z, w * x, w * y, w * z);
        Self {
            r: [
                one - (yy + zz) * two,
                (xy - wz) * two,
                (xz + wy) * two,
                (xy + wz) * two,
                one - (xx + zz) * two,
                (yz - wx) * two,
                (xz - wy) * two,
                (yz + wx) * two,
                one - (xx + yy) * two,
            ],
            t: *t,
        }
    }

    /// The transform with rotation entries `r(i, j)` and translation `t(i)`,
    /// as a literal: where lanes are in memory (the device), a copy of
    /// `self` overwritten entry by entry stayed a copy (a 192-byte memcpy
    /// per product in f32, 7% of a frame with the camera on the ECM). Where
    /// they are SIMD registers (the host) the copy costs nothing and the
    /// literal 0.8% more instructions, so the products below keep their
    /// loops there. The same operations in the same order either way.
    #[inline(always)]
    fn literal(r: impl Fn(usize, usize) -> V<T>, t: impl Fn(usize) -> V<T>) -> Self {
        Self { r: [r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)], t: [t(0), t(1), t(2)] }
    }

    /// `a * self` (the constant transform on the left).
    #[inline(always)]
    pub fn after(&self, a: &Rigid<T>) -> Self {
        if !SIMD_LANES {
            let r = |i: usize, j: usize| self.r[j] * a.r[3 * i] + self.r[3 + j] * a.r[3 * i + 1] + self.r[6 + j] * a.r[3 * i + 2];
            return Self::literal(r, |i| self.t[0] * a.r[3 * i] + self.t[1] * a.r[3 * i + 1] + self.t[2] * a.r[3 * i + 2] + a.t[i]);
        }
        let mut out = *self;
        for i in 0..3 {
            let (a0, a1, a2) = (a.r[3 * i], a.r[3 * i + 1], a.r[3 * i + 2]);
            for j in 0..3 {
                out.r[3 * i + j] = self.r[j] * a0 + self.r[3 + j] * a1 + self.r[6 + j] * a2;
            }
            out.t[i] = self.t[0] * a0 + self.t[1] * a1 + self.t[2] * a2 + a.t[i];
        }
        out
    }

    /// `self * b` (the constant transform on the right).
    #[inline(always)]
    pub fn then(&self, b: &Rigid<T>) -> Self {
        if !SIMD_LANES {
            let r = |i: usize, j: usize| self.r[3 * i] * b.r[j] + self.r[3 * i + 1] * b.r[3 + j] + self.r[3 * i + 2] * b.r[6 + j];
            return Self::literal(r, |i| self.r[3 * i] * b.t[0] + self.r[3 * i + 1] * b.t[1] + self.r[3 * i + 2] * b.t[2] + self.t[i]);
        }
        let mut out = *self;
        for i in 0..3 {
            let (x0, x1, x2) = (self.r[3 * i], self.r[3 * i + 1], self.r[3 * i + 2]);
            for j in 0..3 {
                out.r[3 * i + j] = x0 * b.r[j] + x1 * b.r[3 + j] + x2 * b.r[6 + j];
            }
            out.t[i] = x0 * b.t[0] + x1 * b.t[1] + x2 * b.t[2] + self.t[i];
        }
        out
    }

    /// `self * o`, lane by lane.
    #[inline(always)]
    pub fn then_each(&self, o: &Poses<T>) -> Self {
        if !SIMD_LANES {
            let r = |i: usize, j: usize| self.r[3 * i] * o.r[j] + self.r[3 * i + 1] * o.r[3 + j] + self.r[3 * i + 2] * o.r[6 + j];
            return Self::literal(r, |i| self.r[3 * i] * o.t[0] + self.r[3 * i + 1] * o.t[1] + self.r[3 * i + 2] * o.t[2] + self.t[i]);
        }
        let mut out = *self;
        for i in 0..3 {
            let (x0, x1, x2) = (self.r[3 * i], self.r[3 * i + 1], self.r[3 * i + 2]);
            for j in 0..3 {
                out.r[3 * i + j] = x0 * o.r[j] + x1 * o.r[3 + j] + x2 * o.r[6 + j];
            }
            out.t[i] = x0 * o.t[0] + x1 * o.t[1] + x2 * o.t[2] + self.t[i];
        }
        out
    }

    /// The inverse of every lane's transform.
    #[inline(always)]
    pub fn inverse(&self) -> Self {
        let x = &self.r;
        if !SIMD_LANES {
            return Self::literal(|i, j| x[3 * j + i], |i| -(x[i] * self.t[0] + x[3 + i] * self.t[1] + x[6 + i] * self.t[2]));
        }
        let mut out = *self;
        for i in 0..3 {
            for j in 0..3 {
                out.r[3 * i + j] = self.r[3 * j + i];
            }
        }
        for i in 0..3 {
            out.t[i] = -(out.r[3 * i] * self.t[0] + out.r[3 * i + 1] * self.t[1] + out.r[3 * i + 2] * self.t[2]);
        }
        out
    }

    /// `self * R_z(angle)` given `cos` and `sin` of each lane's angle: the
    /// first two columns turn.
    #[inline(always)]
    pub fn turn_z(&mut self, c: &V<T>, s: &V<T>) {
        for i in 0..3 {
            let (x, y) = (self.r[3 * i], self.r[3 * i + 1]);
            self.r[3 * i] = x * *c + y * *s;
            self.r[3 * i + 1] = y * *c - x * *s;
        }
    }

    /// `self * T_z(d)`: a move along each lane's z column.
    #[inline(always)]
    pub fn slide_z(&mut self, d: &V<T>) {
        for i in 0..3 {
            self.t[i] += self.r[3 * i + 2] * *d;
        }
    }

    /// Every lane's transform of one point.
    #[inline(always)]
    pub fn apply(&self, x: &[T; 3]) -> Points<T> {
        let mut out = self.t;
        for (i, o) in out.iter_mut().enumerate() {
            *o += self.r[3 * i] * x[0] + self.r[3 * i + 1] * x[1] + self.r[3 * i + 2] * x[2];
        }
        out
    }

    /// Each lane's transform of its own point.
    #[inline(always)]
    pub fn apply_each(&self, x: &Points<T>) -> Points<T> {
        let mut out = self.t;
        for (i, o) in out.iter_mut().enumerate() {
            *o += self.r[3 * i] * x[0] + self.r[3 * i + 1] * x[1] + self.r[3 * i + 2] * x[2];
        }
        out
    }

    /// Each lane's rotation of its own direction.
    #[inline(always)]
    pub fn rotate_each(&self, d: &Points<T>) -> Points<T> {
        let mut out = [splat(T::zero()); 3];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.r[3 * i] * d[0] + self.r[3 * i + 1] * d[1] + self.r[3 * i + 2] * d[2];
        }
        out
    }

    /// Every lane's rotation of one direction.
    #[inline(always)]
    pub fn rotate(&self, d: &[T; 3]) -> Points<T> {
        let mut out = [splat(T::zero()); 3];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.r[3 * i] * d[0] + self.r[3 * i + 1] * d[1] + self.r[3 * i + 2] * d[2];
        }
        out
    }

    /// Lane `l` (the last lane beyond the end).
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Rigid<T> {
        Rigid { r: self.r.map(|x| x.at(l)), t: self.t.map(|x| x.at(l)) }
    }

    /// Sets lane `l` to `a`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, a: &Rigid<T>) {
        if l < L {
            for (x, v) in self.r.iter_mut().zip(&a.r) {
                x.0[l] = *v;
            }
            for (x, v) in self.t.iter_mut().zip(&a.t) {
                x.0[l] = *v;
            }
        }
    }
}

/// Particle `s` into lane `l`: its rotation `q`, translation `t` and
/// first `n` joint errors `e`.
#[inline(always)]
pub(super) fn read_lane<T: Real, const S: usize>(s: &Particle<T, S>, l: usize, n: usize, q: &mut [V<T>; 4], t: &mut Points<T>, e: &mut [V<T>]) {
    for k in 0..4 {
        q[k].0[l] = s.pose[k];
    }
    for k in 0..3 {
        t[k].0[l] = s.pose[4 + k];
    }
    for (e, x) in e.iter_mut().zip(&s.errors).take(n) {
        e.0[l] = *x;
    }
}

/// Lane `l` into particle `s` (the pose and the first `n` joint errors;
/// the others stay as they are): [`read_lane`]'s inverse.
#[inline(always)]
pub(super) fn write_lane<T: Real, const S: usize>(s: &mut Particle<T, S>, l: usize, n: usize, q: &[V<T>; 4], t: &Points<T>, e: &[V<T>]) {
    for k in 0..4 {
        s.pose[k] = q[k].at(l);
    }
    for k in 0..3 {
        s.pose[4 + k] = t[k].at(l);
    }
    for (x, e) in s.errors.iter_mut().zip(e).take(n) {
        *x = e.at(l);
    }
}

/// The states of a block of particles, one lane each (the SoA form of
/// [`Particle`]). A block with fewer than `L` particles repeats its last
/// one in the spare lanes, whose results are dropped.
#[derive(Debug, Clone, Copy)]
pub struct Block<T, const S: usize> {
    /// Lumped Error rotation `(w, x, y, z)`.
    pub q: [V<T>; 4],
    /// Lumped Error translation.
    pub t: Points<T>,
    /// Joint errors.
    pub e: [V<T>; S],
    /// Lanes holding particles (`1..=L`).
    pub count: usize,
}

impl<T: Real, const S: usize> Block<T, S> {
    /// Lanes from `states` (at most `L`, at least one).
    #[inline(always)]
    pub fn load(states: &[Particle<T, S>]) -> Self {
        Self::load_n(states, S)
    }

    /// [`load`](Self::load) with only the first `n` joint errors (the
    /// state's length, `Layout::state_len`; the rest zero). Copying all `S`
    /// of a host build's 16 when a scene uses 3 was most of a pass's
    /// transposition into lanes.
    ///
    /// Each entry is written once, gathered over the lanes: a zeroed block
    /// filled lane by lane was a 512-byte copy of zeros per block on the
    /// host (f64, `S` = 16), a library call.
    #[inline(always)]
    pub fn load_n(states: &[Particle<T, S>], n: usize) -> Self {
        let z = splat(T::zero());
        let count = states.len().min(L);
        let Some(last) = states.get(count.wrapping_sub(1)) else { return Block { q: [z; 4], t: [z; 3], e: [z; S], count } };
        let gather = |x: &dyn Fn(&Particle<T, S>) -> T| {
            let mut v = z;
            for (l, o) in v.0.iter_mut().enumerate() {
                *o = x(states.get(l).unwrap_or(last));
            }
            v
        };
        let at = |a: &[T], k: usize| a.get(k).copied().unwrap_or_else(T::zero);
        let q = core::array::from_fn(|k| gather(&|s| at(&s.pose, k)));
        let t = core::array::from_fn(|k| gather(&|s| at(&s.pose, 4 + k)));
        let e = core::array::from_fn(|j| if j < n { gather(&|s| at(&s.errors, j)) } else { z });
        Block { q, t, e, count }
    }

    /// Writes the block's particles back.
    #[inline(always)]
    pub fn store(&self, states: &mut [Particle<T, S>]) {
        self.store_n(states, S)
    }

    /// Writes the block's poses and first `n` joint errors back (the
    /// others stay as they are).
    #[inline(always)]
    pub fn store_n(&self, states: &mut [Particle<T, S>], n: usize) {
        for (l, s) in states.iter_mut().enumerate().take(self.count) {
            write_lane(s, l, n, &self.q, &self.t, &self.e);
        }
    }

    /// Lane by lane, `other`'s lane where `take` is set.
    #[inline(always)]
    pub fn select(&mut self, take: &Mask<T>, other: &Self) {
        for k in 0..4 {
            self.q[k] = V::select(*take, other.q[k], self.q[k]);
        }
        for k in 0..3 {
            self.t[k] = V::select(*take, other.t[k], self.t[k]);
        }
        for (e, o) in self.e.iter_mut().zip(&other.e) {
            *e = V::select(*take, *o, *e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fastmath::FastMath;
    use crate::se3::pose_from_vector;
    use nalgebra::Point3;

    fn close(a: &Poses<f64>, l: usize, p: &Pose<f64>) -> bool {
        let m = Rigid::of(p);
        (0..9).all(|k| (a.r[k].0[l] - m.r[k]).abs() < 1e-12) && (0..3).all(|k| (a.t[k].0[l] - m.t[k]).abs() < 1e-12)
    }

    /// `any` and `all` see every lane (they once read lanes 0-3 only, which
    /// at 8 lanes dropped pairs only lanes 4-7 had under the gate).
    #[test]
    fn masks_read_every_lane() {
        for l in 0..L {
            let mut one = Mask::<f64>::splat(false);
            one.set(l, true);
            assert!(one.any() && !one.all(), "lane {l} alone");
            let mut all_but = Mask::<f64>::splat(true);
            all_but.set(l, false);
            assert!(all_but.any() && !all_but.all(), "every lane but {l}");
        }
        assert!(Mask::<f32>::splat(true).all() && !Mask::<f32>::splat(false).any());
    }

    /// `exp_sums` adds in the order of 4-lane blocks whatever `L` is: four
    /// running sums over the indexes `j, j + 4, ...`, then added in order,
    /// bit for bit, for lengths that fill no block, some and a tail.
    #[test]
    fn exp_sums_keep_the_four_lane_order() {
        let mut u = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            u ^= u << 13;
            u ^= u >> 7;
            u ^= u << 17;
            (u >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in 0..3 * L + 3 {
            let x: heapless::Vec<f64, 64> = (0..n).map(|_| -20.0 * next()).collect();
            let y: heapless::Vec<f64, 64> = (0..n).map(|_| -5.0 * next()).collect();
            let (shift, a) = (-1.5, 0.37);
            let mut want = [[0.0f64; 4]; 2];
            for i in 0..n {
                let w = (x[i] + y[i] * a - shift).fast_exp();
                want[0][i % 4] += w;
                want[1][i % 4] += w * w;
            }
            let total = |s: &[f64; 4]| ((s[0] + s[1]) + s[2]) + s[3];
            let (s, s2) = exp_sums(&x, Some((&y, a)), shift);
            assert_eq!((s.to_bits(), s2.to_bits()), (total(&want[0]).to_bits(), total(&want[1]).to_bits()), "n = {n}");
        }
    }

    #[test]
    fn lane_products_match_nalgebra() {
        let p: [Pose<f64>; L] = core::array::from_fn(|l| pose_from_vector(&[0.1 * l as f64, -0.3, 0.2, 0.01, 0.02 * l as f64, -0.5]));
        let a = pose_from_vector(&[0.5, 0.1, -0.7, 0.3, -0.1, 0.2]);
        let mut q = [splat(0.0); 4];
        let mut t = [splat(0.0); 3];
        for l in 0..L {
            let r = p[l].rotation;
            q[0].0[l] = r.w;
            q[1].0[l] = r.i;
            q[2].0[l] = r.j;
            q[3].0[l] = r.k;
            for k in 0..3 {
                t[k].0[l] = p[l].translation.vector[k];
            }
        }
        let x = Poses::from_quaternions(&q, &t);
        let ra = Rigid::of(&a);
        let (after, then, each, inv) = (x.after(&ra), x.then(&ra), x.then_each(&x.inverse()), x.inverse());
        let mut turned = x;
        let (c, s) = (splat(0.3f64.cos()), splat(0.3f64.sin()));
        turned.turn_z(&c, &s);
        let mut slid = x;
        slid.slide_z(&splat(0.25));
        let z = nalgebra::Vector3::z_axis();
        for l in 0..L {
            assert!(close(&x, l, &p[l]));
            assert!(close(&after, l, &(a * p[l])));
            assert!(close(&then, l, &(p[l] * a)));
            assert!(close(&each, l, &Pose::identity()));
            assert!(close(&inv, l, &p[l].inverse()));
            let rz = Pose::from_parts(Default::default(), nalgebra::UnitQuaternion::from_axis_angle(&z, 0.3));
            assert!(close(&turned, l, &(p[l] * rz)));
            assert!(close(&slid, l, &(p[l] * Pose::translation(0.0, 0.0, 0.25))));
            let pt = x.apply(&[0.1, 0.2, 0.3]);
            let want = p[l] * Point3::new(0.1, 0.2, 0.3);
            assert!((0..3).all(|k| (pt[k].0[l] - want[k]).abs() < 1e-12));
        }
        assert_eq!(Rigid::of(&a).then(&Rigid::of(&a.inverse())).apply(&[1.0, 2.0, 3.0]).map(|v| (v * 1e9).round()), [1e9, 2e9, 3e9]);
    }
}

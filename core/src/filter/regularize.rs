//! The move between update stages: a regularisation kernel shaped by the
//! cloud (the regularised particle filter of Musso, Oudjane and Le Gland,
//! "Improving regularised particle filters", in Sequential Monte Carlo
//! Methods in Practice, 2001, with the shrinkage of Liu and West, 2001).
//!
//! Why: after a stage re-samples, many particles are copies of a few. They
//! must be moved apart before the next stage weighs them, or the frame ends
//! on a handful of distinct states (starvation). A move drawn from the
//! motion model's walk is axis-aligned and the same for every frame, but
//! after a sharp frame the posterior is a narrow, tilted ridge: the Lumped
//! Error's rotation, the wrist joints' errors and the translation trade
//! against each other, and most axis-aligned moves leave the ridge. The
//! kernel here is the cloud's own covariance `Sigma`, so moves run along the
//! ridge at the ridge's width. Each state `x_i` becomes
//! `mu + a (x_i - mu) + h L z_i` with `L L^T = Sigma`, `z_i ~ N(0, I)` and
//! `a = sqrt(1 - h^2)`: the cloud's mean and covariance stay as they were
//! (no inflation, however many stages), and `h` (`Config::stage_jitter`) is
//! the fraction of the spread a move covers.
//!
//! Coordinates: the slow state, the Lumped Error in the walk's chart at
//! frame n_b (see `motion`) relative to a reference particle,
//! `T_i = T_ref M D_i M^-1`, `D_i = [R(q_i) | v_i]`, `w_i = 2 vec(q_i)`, then the tracked
//! joint errors: `x_i = (w_i, v_i, e_i)`. The camera-reading noise (drawn
//! afresh every frame) is left as it is.

use super::config::SMALL_DIM;
use super::lanes::{add_by_groups, add_to_group, fastest, group_total, quat_mul, quat_rotate, read_lane, splat, write_lane, Group, Mask, Pass, Points, GROUP, L, V};
use super::threads::{add_each, each_mut, sum_chunks};
use super::motion::normal_pairs;
use super::storage::Particle;
use crate::rng::Stream;
use crate::se3::Pose;
use crate::Real;

/// Largest state the kernel handles: 6 Lumped Error coordinates and up to
/// 18 joint errors (a larger state keeps the motion model's jitter).
pub(super) const MAX_DIM: usize = 24;

/// Entries of a packed lower triangle of `MAX_DIM` rows.
const TRIANGLE: usize = MAX_DIM * (MAX_DIM + 1) / 2;

/// The stream tag of the kernel's normals (apart from the walk's).
const TAG: u64 = 0x5e60;

/// A rigid transform as a unit quaternion `(w, x, y, z)` and a translation,
/// the same for every lane.
#[derive(Clone, Copy)]
struct Fixed<T> {
    q: [V<T>; 4],
    t: Points<T>,
}

impl<T: Real> Fixed<T> {
    fn of(p: &Pose<T>) -> Self {
        let (q, t) = (p.rotation.quaternion(), &p.translation.vector);
        Fixed { q: [splat(q.w), splat(q.i), splat(q.j), splat(q.k)], t: [splat(t.x), splat(t.y), splat(t.z)] }
    }
}

/// `a x b` for per-lane `x = (q, t)`: `(q_a q q_b, t_a + R_a (t + R(q) t_b))`.
#[inline(always)]
fn between<T: Real>(a: &Fixed<T>, q: &[V<T>; 4], t: &Points<T>, b: &Fixed<T>) -> ([V<T>; 4], Points<T>) {
    let rb = quat_rotate(q, &b.t);
    let inner = [t[0] + rb[0], t[1] + rb[1], t[2] + rb[2]];
    let ra = quat_rotate(&a.q, &inner);
    (quat_mul(&quat_mul(&a.q, q), &b.q), [a.t[0] + ra[0], a.t[1] + ra[1], a.t[2] + ra[2]])
}

/// The states of `chunk` (at most [`L`]; a short chunk repeats its last
/// state in the spare lanes) in the kernel's coordinates (`errors` joint
/// errors; the rest zero). Read straight from the particles, not through a
/// [`Block`](super::lanes::Block), whose `S` joint errors (16 on a host)
/// cost more to move into lanes than the rest of this pass. The pose is
/// normalised first, as a stored quaternion may have drifted from unit
/// length by rounding.
#[inline(always)]
fn coordinates<T: Real, const S: usize, const D: usize>(chunk: &[Particle<T, S>], to_chart: &Fixed<T>, m: &Fixed<T>, errors: usize) -> [V<T>; D] {
    let zero = splat(T::zero());
    let mut out = [zero; D];
    let (mut q, mut t) = ([zero; 4], [zero; 3]);
    let Some(last) = chunk.last() else { return out };
    for l in 0..L {
        read_lane(chunk.get(l).unwrap_or(last), l, errors, &mut q, &mut t, &mut out[6..]);
    }
    let [w, x, y, z] = q;
    let inv = splat(T::one()) / (w * w + x * x + y * y + z * z).sqrt();
    let q = [w * inv, x * inv, y * inv, z * inv];
    let (q, t) = between(to_chart, &q, &t, m);
    // Rotation coordinates `2 vec(q)` with `q_w >= 0`: for a cloud a few
    // degrees wide as good a chart as the rotation vector (they agree to
    // the cube of the angle), and no trigonometry per particle.
    let two = splat(T::one() + T::one());
    let two = V::select(q[0].lt(splat(T::zero())), -two, two);
    for (o, v) in out.iter_mut().zip([q[1] * two, q[2] * two, q[3] * two, t[0], t[1], t[2]]) {
        *o = v;
    }
    out
}

/// Lanes `0..count`.
#[inline(always)]
fn lanes_below<T: Real>(count: usize) -> Mask<T> {
    let mut m = Mask::splat(false);
    for l in 0..count.min(L) {
        m.set(l, true);
    }
    m
}

/// The cloud's mean and packed covariance (lower triangle, row by row) in
/// the kernel's coordinates: one pass, lanes added in lane order. The
/// coordinates are small (relative to the reference), so the one-pass sums
/// lose nothing that matters.
struct Moments<'a, T, const S: usize, const D: usize> {
    states: &'a [Particle<T, S>],
    to_chart: Fixed<T>,
    m: Fixed<T>,
    errors: usize,
}

impl<T: Real, const S: usize, const D: usize> Pass for Moments<'_, T, S, D> {
    /// Per coordinate the [`GROUP`]'s lane sums, and the packed second
    /// moments.
    type Out = ([Group<T>; D], [T; TRIANGLE]);
    #[inline(always)]
    fn run(self) -> Self::Out {
        let d = (6 + self.errors).min(D);
        let zero = splat(T::zero());
        let mut mean = [[T::zero(); GROUP]; D];
        // Scalars, each block's lanes added in lane order (by groups, the
        // same bits for any `L`): lane sums here would be 4.8 KiB of stack
        // at f32, more than a firmware can spare.
        let mut cov = [T::zero(); TRIANGLE];
        for chunk in self.states.chunks(L) {
            let used = lanes_below::<T>(chunk.len());
            let mut x = coordinates::<T, S, D>(chunk, &self.to_chart, &self.m, self.errors);
            for v in x.iter_mut().take(d) {
                *v = V::select(used, *v, zero);
            }
            // (Iterators, not `x[j]`: the firmware's link check must see
            // that no index can go out of bounds.)
            let mut k = 0;
            for (i, (m, xi)) in mean.iter_mut().zip(x.iter()).enumerate().take(d) {
                add_to_group(m, xi);
                for xj in x.iter().take(i + 1) {
                    if let Some(c) = cov.get_mut(k) {
                        add_by_groups(c, &(*xi * *xj));
                    }
                    k += 1;
                }
            }
        }
        (mean, cov)
    }
}

/// Moves every state: `x <- mu + a (x - mu) + h L z`.
struct Move<'a, T, const S: usize, const D: usize> {
    states: &'a mut [Particle<T, S>],
    to_chart: Fixed<T>,
    from_chart: Fixed<T>,
    m: Fixed<T>,
    m_inv: Fixed<T>,
    errors: usize,
    mean: [T; MAX_DIM],
    /// The covariance's Cholesky factor, packed like [`Moments`]'.
    factor: [T; TRIANGLE],
    a: T,
    h: T,
    stream: Stream,
    /// The index of `states[0]` among all particles (its stream's).
    first: usize,
}

impl<T: Real, const S: usize, const D: usize> Pass for Move<'_, T, S, D> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        let d = (6 + self.errors).min(D);
        let (zero, one, half) = (splat(T::zero()), splat(T::one()), T::of(0.5));
        let mut first = self.first;
        for chunk in self.states.chunks_mut(L) {
            let x = coordinates::<T, S, D>(chunk, &self.to_chart, &self.m, self.errors);
            // Box-Muller from each particle's own stream.
            let mut z = [zero; D];
            for (k, pair) in z.chunks_mut(2).take(d.div_ceil(2)).enumerate() {
                let (z0, z1) = normal_pairs::<T>(self.stream, first, k as u64);
                for (o, v) in pair.iter_mut().zip([z0, z1]) {
                    *o = v;
                }
            }
            let mut y = [zero; D];
            let mut ok = Mask::splat(true);
            let mut k = 0;
            for (i, ((yi, xi), mean)) in y.iter_mut().zip(x.iter()).zip(self.mean.iter()).enumerate().take(d) {
                let mut step = zero;
                for zj in z.iter().take(i + 1) {
                    step += *zj * self.factor.get(k).copied().unwrap_or_else(T::zero);
                    k += 1;
                }
                let mu = splat(*mean);
                *yi = mu + (*xi - mu) * self.a + step * self.h;
                ok = ok.and(yi.finite());
            }
            let hv = [y[0] * half, y[1] * half, y[2] * half];
            let w2 = one - (hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2]);
            ok = ok.and(zero.lt(w2));
            let dq = [V::select(ok, w2, one).sqrt(), hv[0], hv[1], hv[2]];
            let (q, t) = between(&self.from_chart, &dq, &[y[3], y[4], y[5]], &self.m_inv);
            // A state the move would make non-finite or off the chart stays.
            for (l, s) in chunk.iter_mut().enumerate().filter(|(l, _)| ok.get(*l)) {
                write_lane(s, l, self.errors, &q, &t, &y[6..]);
            }
            first += chunk.len();
        }
    }
}

/// The sums of [`Moments`] over `states` on up to `threads` threads: each
/// chunk's from zero, the chunks' added in chunk order ([`sum_chunks`]);
/// `None` for no states.
fn moments<T: Real, const S: usize, const D: usize>(threads: usize, states: &[Particle<T, S>], to_chart: Fixed<T>, m: Fixed<T>, errors: usize) -> Option<([T; MAX_DIM], [T; TRIANGLE])> {
    let chunk = |_, states: &[Particle<T, S>]| fastest(Moments::<T, S, D> { states, to_chart, m, errors });
    let (groups, cov) = sum_chunks(threads, states, chunk, |(tm, tc), (mean, cov)| {
        for (t, g) in tm.iter_mut().zip(&mean) {
            add_each(t, g);
        }
        add_each(tc, &cov);
    })?;
    let mut sums = [T::zero(); MAX_DIM];
    for (o, g) in sums.iter_mut().zip(&groups) {
        *o = group_total(g);
    }
    Some((sums, cov))
}

/// Moves `states` (equally weighted: just re-sampled) by the kernel with
/// bandwidth `h` in (0, 1]. `errors` is the number of tracked joint errors
/// (the first entries of each error list), `m` the walk's chart
/// `FK_{n_b}(q~)`. Returns false (and moves nothing) when the state is
/// larger than [`MAX_DIM`] or the cloud's covariance is degenerate.
/// Both passes spread over up to `threads` threads, with the same bits for
/// any count (`threads`).
pub(super) fn regularize<T: Real, const S: usize>(states: &mut [Particle<T, S>], errors: usize, m: &Pose<T>, h: T, st: Stream, threads: usize) -> bool {
    let Some(first) = states.first() else { return false };
    if 6 + errors > MAX_DIM || errors > S || !(h > T::zero()) {
        return false;
    }
    // (`min` again so that every index below is seen to be in bounds.)
    let d = (6 + errors).min(MAX_DIM);
    let h = if h > T::one() { T::one() } else { h };
    let p = &first.pose;
    let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(p[0], p[1], p[2], p[3]));
    let reference = Pose::from_parts(nalgebra::Translation3::new(p[4], p[5], p[6]), q);
    let (to_chart, from_chart) = (Fixed::of(&(m.inverse() * reference.inverse())), Fixed::of(&(reference * m)));
    let (m_inv, m) = (Fixed::of(&m.inverse()), Fixed::of(m));
    // The per-block arrays sized for the state (`SMALL_DIM`).
    let small = d <= SMALL_DIM;
    let moments = if small { moments::<T, S, SMALL_DIM>(threads, states, to_chart, m, errors) } else { moments::<T, S, MAX_DIM>(threads, states, to_chart, m, errors) };
    let Some((sum, mut cov)) = moments else { return false };
    let n = T::of(states.len() as f64);
    let mean = sum.map(|x| x / n);
    // Row i of the packed triangle starts at i (i + 1) / 2.
    let at = |i: usize, j: usize| i * (i + 1) / 2 + j;
    for (i, mi) in mean.iter().enumerate().take(d) {
        for (j, mj) in mean.iter().enumerate().take(i + 1) {
            if let Some(c) = cov.get_mut(at(i, j)) {
                *c = *c / n - *mi * *mj;
            }
        }
    }
    // Cholesky factor, in place; a tiny ridge on the diagonal keeps a state
    // with no spread (an error the frames never moved) from making the
    // factor fail.
    let get = |c: &[T; TRIANGLE], i: usize, j: usize| c.get(at(i, j)).copied().unwrap_or_else(T::zero);
    let trace = (0..d).fold(T::zero(), |a, i| a + get(&cov, i, i));
    let ridge = trace / T::of(d as f64) * T::of(1e-9) + T::of(1e-30);
    for j in 0..d {
        let mut diag = get(&cov, j, j) + ridge;
        for k in 0..j {
            diag -= get(&cov, j, k) * get(&cov, j, k);
        }
        if !(diag > T::zero()) {
            return false;
        }
        let root = diag.sqrt();
        if let Some(c) = cov.get_mut(at(j, j)) {
            *c = root;
        }
        for i in j + 1..d {
            let mut v = get(&cov, i, j);
            for k in 0..j {
                v -= get(&cov, i, k) * get(&cov, j, k);
            }
            if let Some(c) = cov.get_mut(at(i, j)) {
                *c = v / root;
            }
        }
    }
    let a = (T::one() - h * h).sqrt();
    let stream = st.fork(TAG);
    each_mut(threads, states, L, |first, states| {
        if small {
            fastest(Move::<T, S, SMALL_DIM> { states, to_chart, from_chart, m, m_inv, errors, mean, factor: cov, a, h, stream, first });
        } else {
            fastest(Move::<T, S, MAX_DIM> { states, to_chart, from_chart, m, m_inv, errors, mean, factor: cov, a, h, stream, first });
        }
    });
    true
}

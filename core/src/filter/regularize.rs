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

use super::storage::Particle;
use crate::rng::Stream;
use crate::se3::Pose;
use crate::Real;
use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};

/// Largest state the kernel handles: 6 Lumped Error coordinates and up to
/// 18 joint errors (a larger state keeps the motion model's jitter).
pub(super) const MAX_DIM: usize = 24;

/// The stream tag of the kernel's normals (apart from the walk's).
const TAG: u64 = 0x5e60;

fn pose_of<T: Real, const S: usize>(s: &Particle<T, S>) -> Pose<T> {
    let p = &s.pose;
    let q = UnitQuaternion::new_normalize(Quaternion::new(p[0], p[1], p[2], p[3]));
    Pose::from_parts(Translation3::new(p[4], p[5], p[6]), q)
}

/// Particle `s` in the kernel's coordinates (`errors` joint errors).
fn coordinates<T: Real, const S: usize>(s: &Particle<T, S>, to_chart: &Pose<T>, m: &Pose<T>, errors: usize) -> [T; MAX_DIM] {
    let d = to_chart * pose_of(s) * m;
    // Rotation coordinates `2 vec(q)` with `q_w >= 0`: for a cloud a few
    // degrees wide as good a chart as the rotation vector (they agree to
    // the cube of the angle), and no trigonometry per particle.
    let q = d.rotation.quaternion();
    let two = if q.w < T::zero() { -(T::one() + T::one()) } else { T::one() + T::one() };
    let t = &d.translation;
    let mut x = [T::zero(); MAX_DIM];
    let head = [q.i * two, q.j * two, q.k * two, t.x, t.y, t.z];
    for (o, v) in x.iter_mut().zip(head.into_iter().chain(s.errors.iter().take(errors).copied())) {
        *o = v;
    }
    x
}

/// Moves `states` (equally weighted: just re-sampled) by the kernel with
/// bandwidth `h` in (0, 1]. `errors` is the number of tracked joint errors
/// (the first entries of each error list), `m` the walk's chart
/// `FK_{n_b}(q~)`. Returns false (and moves nothing) when the state is
/// larger than [`MAX_DIM`] or the cloud's covariance is degenerate.
pub(super) fn regularize<T: Real, const S: usize>(states: &mut [Particle<T, S>], errors: usize, m: &Pose<T>, h: T, st: Stream) -> bool {
    let Some(first) = states.first() else { return false };
    if 6 + errors > MAX_DIM || errors > S || !(h > T::zero()) {
        return false;
    }
    // (`min` again so that every index below is seen to be in bounds.)
    let d = (6 + errors).min(MAX_DIM);
    let h = if h > T::one() { T::one() } else { h };
    let reference = pose_of(first);
    let to_chart = m.inverse() * reference.inverse();
    let from_chart = reference * m;
    let m_inv = m.inverse();
    // Mean and covariance (one pass: the coordinates are small, relative
    // to the reference, so the sums lose nothing that matters).
    let n = T::of(states.len() as f64);
    let mut mean = [T::zero(); MAX_DIM];
    let mut cov = [[T::zero(); MAX_DIM]; MAX_DIM];
    for s in states.iter() {
        let x = coordinates(s, &to_chart, m, errors);
        for (i, (m, row)) in mean.iter_mut().zip(cov.iter_mut()).enumerate().take(d) {
            *m += x[i];
            for (c, xj) in row.iter_mut().zip(x.iter()).take(i + 1) {
                *c += x[i] * *xj;
            }
        }
    }
    for x in mean[..d].iter_mut() {
        *x /= n;
    }
    for (i, row) in cov.iter_mut().enumerate().take(d) {
        let mi = mean[i];
        for (c, mj) in row.iter_mut().zip(mean.iter()).take(i + 1) {
            *c = *c / n - mi * *mj;
        }
    }
    // Cholesky factor, in place in the lower triangle; a tiny ridge on the
    // diagonal keeps a state with no spread (an error the frames never
    // moved) from making the factor fail.
    let trace = (0..d).fold(T::zero(), |a, i| a + cov[i][i]);
    let ridge = trace / T::of(d as f64) * T::of(1e-9) + T::of(1e-30);
    for j in 0..d {
        let mut diag = cov[j][j] + ridge;
        for k in 0..j {
            diag -= cov[j][k] * cov[j][k];
        }
        if !(diag > T::zero()) {
            return false;
        }
        let root = diag.sqrt();
        cov[j][j] = root;
        for i in j + 1..d {
            let mut v = cov[i][j];
            for k in 0..j {
                v -= cov[i][k] * cov[j][k];
            }
            cov[i][j] = v / root;
        }
    }
    let a = (T::one() - h * h).sqrt();
    let st = st.fork(TAG);
    for (index, s) in states.iter_mut().enumerate() {
        let x = coordinates(s, &to_chart, m, errors);
        let mut z = [T::zero(); MAX_DIM];
        for (k, pair) in z.chunks_mut(2).take(d.div_ceil(2)).enumerate() {
            // Box-Muller from the particle's own stream.
            let u1: T = st.unit(index, 2 * k as u64);
            let u2: T = st.unit(index, 2 * k as u64 + 1);
            let r = (-(T::one() + T::one()) * u1.ln()).sqrt();
            let (sn, cs) = (T::two_pi() * u2).sin_cos();
            for (o, v) in pair.iter_mut().zip([r * cs, r * sn]) {
                *o = v;
            }
        }
        let mut y = [T::zero(); MAX_DIM];
        for (i, (yi, row)) in y.iter_mut().zip(cov.iter()).enumerate().take(d) {
            let step = row.iter().zip(z.iter()).take(i + 1).fold(T::zero(), |acc, (c, zk)| acc + *c * *zk);
            *yi = mean[i] + a * (x[i] - mean[i]) + h * step;
        }
        if !y.iter().all(|v| v.is_finite()) {
            continue;
        }
        let half = Vector3::new(y[0], y[1], y[2]) * T::of(0.5);
        let w2 = T::one() - half.norm_squared();
        if !(w2 > T::zero()) {
            continue;
        }
        let rotation = UnitQuaternion::new_unchecked(Quaternion::from_parts(w2.sqrt(), half));
        let dp = Pose::from_parts(Translation3::new(y[3], y[4], y[5]), rotation);
        let t = from_chart * dp * m_inv;
        let q = t.rotation;
        s.pose = [q.w, q.i, q.j, q.k, t.translation.x, t.translation.y, t.translation.z];
        for (e, v) in s.errors.iter_mut().zip(y.iter().skip(6).take(errors)) {
            *e = *v;
        }
    }
    true
}

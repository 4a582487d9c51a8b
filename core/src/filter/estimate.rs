//! The point estimate from weighted particles, in one pass over them.
//!
//! Translations and joint errors are weighted arithmetic means. Rotations
//! are not a vector space, so averaging axis-angle vectors is only an
//! approximation (SPEC trap). The rotation estimate is the weighted chordal
//! L2 mean on SO(3): the rotation nearest (in the Frobenius norm) to
//! `M = sum_i w_i R_i` (Hartley, Trumpf, Dai and Li, "Rotation Averaging",
//! IJCV 2013, section 5.3), found from `M` alone by the iteration of Müller,
//! Bender, Chentanez and Macklin ("A Robust Method to Extract the Rotational
//! Part of Deformations", 2016; nalgebra's `from_matrix_eps`) started at the
//! best particle. It is O(N) with a closed form per particle, and for a
//! cloud a few degrees wide it agrees with the geodesic (Karcher) mean to
//! the cube of the spread (held by a test: 1e-6 rad for a cloud 2.5 degrees
//! wide).

use super::frame::{ArmFrame, Model};
use super::kernel::arm_fk_inverse;
use super::lanes::{fastest, Block, Pass, Poses, L};
use super::storage::Particle;
use super::threads::add_each;
use super::types::Estimate;
use crate::kinematics::Kinematics;
use crate::se3::{so3_log, vector_from_pose, Pose};
use crate::Real;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

/// Each lane's Lumped Error as reported: `G(q~, n) T_slow` with
/// camera-reading noise in the Lumped Error modes (`motion`), else the
/// particle's own.
pub(super) fn reported_lumped<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    arm: Option<&ArmFrame<T>>,
    b: &Block<T, S>,
) -> Poses<T> {
    let slow = Poses::from_quaternions(&b.q, &b.t);
    let lay = m.layout;
    match arm {
        Some(arm) if lay.noise_count > 0 && lay.camera_count == 0 => match arm_fk_inverse(m, arm, b) {
            Some(inv) => inv.after(&arm.base_inv_fk).then(&arm.camera_base_from_base).then_each(&slow),
            None => slow,
        },
        _ => slow,
    }
}

/// Lane `l` of `p` as a pose.
pub(super) fn lane_pose<T: Real>(p: &Poses<T>, l: usize) -> Pose<T> {
    let r = Matrix3::from_fn(|i, j| p.r[3 * i + j].at(l));
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Pose::from_parts(Translation3::new(p.t[0].at(l), p.t[1].at(l), p.t[2].at(l)), q)
}

/// A state's joint errors as reported: tool errors, then camera-arm
/// errors with the reading noise included.
pub(super) fn reported_errors<T: Real, K: Kinematics<T>, const S: usize>(m: &Model<'_, T, K>, s: &Particle<T, S>) -> [T; S] {
    let lay = m.layout;
    let mut e = [T::zero(); S];
    for (o, x) in lay.tool_mut(&mut e).iter_mut().zip(lay.tool(&s.errors)) {
        *o = *x;
    }
    if lay.camera_count > 0 {
        m.camera_offsets(&s.errors, lay.camera_mut(&mut e));
    }
    e
}

/// The weighted estimate of `states` with log-weights `log_w`; `arm` is the
/// camera arm at the last frame's readings (for the reported Lumped Error).
/// The weighted sums run in chunks on up to `threads` threads (`threads`:
/// the same bits for any count), each chunk compiled for AVX2 where the
/// processor has it ([`fastest`]; with the camera on an arm each block's
/// reported Lumped Error runs the arm's kinematics, and as baseline SSE2
/// code the estimate took 5% of a step).
pub(super) fn compute<T: Real, K: Kinematics<T> + Sync, const S: usize>(
    m: &Model<'_, T, K>,
    arm: Option<&ArmFrame<T>>,
    states: &[Particle<T, S>],
    log_w: &[T],
    threads: usize,
) -> Estimate<T, S> {
    let n = states.len().min(log_w.len());
    let (states, log_w) = (&states[..n], &log_w[..n]);
    let max = if log_w.is_empty() { T::zero() } else { super::lanes::max_of(log_w, None) };
    let best = log_w.iter().position(|&w| w == max).unwrap_or(0);
    let total = super::lanes::exp_sums(log_w, None, max).0;
    let k = (m.layout.tool_count + m.layout.camera_count).min(S);
    let chunk = |first: usize, states: &[Particle<T, S>]| {
        let log_w = log_w.get(first..).unwrap_or(&[]);
        fastest(Compute { m, arm, states, log_w, max, total, best: best.checked_sub(first), k })
    };
    // Chunks' sums added in chunk order, each from zero.
    let sums = super::threads::sum_chunks(threads, states, chunk, |t, c| {
        add_each(&mut t.rot, &c.rot);
        add_each(&mut t.trans, &c.trans);
        add_each(&mut t.errors, &c.errors);
        t.best_pose = t.best_pose.or(c.best_pose);
    });
    let Sums { rot, trans, errors, best_pose } = sums.unwrap_or(Sums { rot: [T::zero(); 9], trans: [T::zero(); 3], errors: [T::zero(); S], best_pose: None });
    let best_pose = best_pose.unwrap_or_else(Pose::identity);
    let mean = Matrix3::from_fn(|i, j| rot[3 * i + j]);
    let r = UnitQuaternion::from_matrix_eps(&mean, T::EPSILON, 64, best_pose.rotation);
    let w = so3_log(&r);
    let best_errors = states.get(best).map_or([T::zero(); S], |s| reported_errors(m, s));
    Estimate {
        lumped: [w.x, w.y, w.z, trans[0], trans[1], trans[2]],
        errors,
        error_count: k,
        best_lumped: vector_from_pose(&best_pose),
        best_errors,
    }
}

/// One chunk's weighted sums ([`compute`]).
struct Sums<T: Real, const S: usize> {
    rot: [T; 9],
    trans: [T; 3],
    errors: [T; S],
    /// The best particle's reported Lumped Error, if in this chunk.
    best_pose: Option<Pose<T>>,
}

/// One chunk of [`compute`], as a [`Pass`]: `log_w` from the chunk's first
/// particle, weights `e^(log_w - max) / total`, `best` the best particle's
/// index in the chunk (if there), `k` the reported joint errors.
struct Compute<'a, 'm, T: Real, K, const S: usize> {
    m: &'a Model<'m, T, K>,
    arm: Option<&'a ArmFrame<T>>,
    states: &'a [Particle<T, S>],
    log_w: &'a [T],
    max: T,
    total: T,
    best: Option<usize>,
    k: usize,
}

impl<T: Real, K: Kinematics<T>, const S: usize> Pass for Compute<'_, '_, T, K, S> {
    type Out = Sums<T, S>;
    #[inline(always)]
    fn run(self) -> Self::Out {
        let (m, arm, log_w, max, total) = (self.m, self.arm, self.log_w, self.max, self.total);
        let mut out = Sums { rot: [T::zero(); 9], trans: [T::zero(); 3], errors: [T::zero(); S], best_pose: None };
        let mut start = 0;
        for chunk in self.states.chunks(L) {
            let p = reported_lumped(m, arm, &Block::load(chunk));
            let ws = super::lanes::exp_chunk(log_w, start, max);
            for (l, s) in chunk.iter().enumerate() {
                let w = ws.at(l) / total;
                for (o, r) in out.rot.iter_mut().zip(&p.r) {
                    *o += w * r.at(l);
                }
                for (o, t) in out.trans.iter_mut().zip(&p.t) {
                    *o += w * t.at(l);
                }
                let e = reported_errors(m, s);
                for (o, x) in out.errors.iter_mut().zip(&e).take(self.k) {
                    *o += w * *x;
                }
                if Some(start + l) == self.best {
                    out.best_pose = Some(lane_pose(&p, l));
                }
            }
            start += chunk.len();
        }
        out
    }
}

/// Unit-weight chordal mean of rotations (for the test against the Karcher mean).
#[cfg(test)]
fn chordal_mean(rs: &[UnitQuaternion<f64>]) -> UnitQuaternion<f64> {
    let mut m = Matrix3::zeros();
    for r in rs {
        m += r.to_rotation_matrix().matrix() / rs.len() as f64;
    }
    UnitQuaternion::from_matrix_eps(&m, f64::EPSILON, 64, rs[0])
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::so3_exp;
    use nalgebra::Vector3;

    /// The Karcher mean by Gauss-Newton, written independently of the estimate.
    fn karcher(rs: &[UnitQuaternion<f64>]) -> UnitQuaternion<f64> {
        let mut m = rs[0];
        for _ in 0..50 {
            let step = rs.iter().map(|r| so3_log(&(m.inverse() * r))).sum::<Vector3<f64>>() / rs.len() as f64;
            m *= so3_exp(&step);
        }
        m
    }

    #[test]
    fn chordal_mean_matches_karcher_for_a_tight_cloud() {
        // 40 rotations scattered by up to 3 degrees about a base rotation.
        let base = so3_exp(&Vector3::new(0.4, -1.2, 2.0));
        let rs: Vec<_> = (0..40)
            .map(|i| {
                let a = i as f64 * 2.399;
                let d = Vector3::new(a.sin(), (1.7 * a).cos(), (0.3 * a).sin()) * 0.05 * ((i % 7) as f64 / 7.0);
                base * so3_exp(&d)
            })
            .collect();
        let (c, k) = (chordal_mean(&rs), karcher(&rs));
        // They differ at third order in the spread (here up to 0.043 rad):
        // 1.0e-6 rad, by an independent computation (polar factor of the
        // mean matrix against Gauss-Newton on the geodesic mean).
        assert!(c.angle_to(&k) < 1e-5, "{}", c.angle_to(&k));
        // And it is not the naive axis-angle average.
        let naive = so3_exp(&(rs.iter().map(so3_log).sum::<Vector3<f64>>() / rs.len() as f64));
        assert!(naive.angle_to(&k) > 1e-4);
    }
}

//! The camera's shake shared between tools under one camera arm
//! (`multi`): the camera-reading noise the particles carry after a step,
//! what the frame said of it ([`TrackerIn::shake_likelihood`]), and
//! weighing the particles by what other tools' frames said
//! ([`TrackerIn::weigh_by_noise`]).

use super::config::MAX_READINGS;
use super::storage::Particles;
use super::types::{CameraNoise, StepError};
use super::TrackerIn;
use crate::kinematics::Kinematics;
use crate::Real;
use rand_core::Rng;

/// The least precision a tool's frame must add to a camera reading's noise,
/// in prior precisions, for it to count: where the posterior is barely
/// narrower than the prior, `posterior / prior` divides two nearly equal
/// precisions estimated from a finite cloud, and its mean is a ratio of
/// noise (measured: means of 5 prior deviations from an ECM roll the tool
/// hardly sees).
pub const MIN_SHAKE_GAIN: f64 = 1.0;

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// The settings' camera-reading noise prior, `N(0,
    /// diag(camera_joint_noise_std^2))`; `None` when the tracker draws no
    /// such noise (a stationary camera, or no `camera_joint_noise_std`).
    pub fn noise_prior(&self) -> Option<CameraNoise<T>> {
        let count = self.layout.noise_count;
        (count > 0).then(|| CameraNoise::centred(self.config.camera_joint_noise_std.get(..count).unwrap_or(&[])))
    }

    /// The camera-reading noise the particles carry after the last step
    /// (this frame's shake, `motion`), as its weighted mean and standard
    /// deviation per camera-arm reading: the posterior marginal of the
    /// noise. `None` when the tracker draws no such noise or has not yet
    /// stepped on a frame that showed the tool.
    pub fn camera_noise(&self) -> Option<CameraNoise<T>> {
        let count = self.layout.noise_count;
        if count == 0 || self.fresh {
            return None;
        }
        let live = self.live();
        let (states, log_w) = (&self.particles.states()[..live], &self.particles.log_w()[..live]);
        let max = log_w.iter().copied().fold(log_w.first().copied()?, |a, b| if b > a { b } else { a });
        let mut out = CameraNoise::centred(&[]);
        out.count = count;
        let (mut sum, mut second) = (T::zero(), [T::zero(); MAX_READINGS]);
        for (s, w) in states.iter().zip(log_w) {
            let w = (*w - max).exp();
            sum += w;
            for ((m, s2), n) in out.mean.iter_mut().zip(second.iter_mut()).zip(self.layout.noise(&s.errors)) {
                *m += w * *n;
                *s2 += w * *n * *n;
            }
        }
        for ((m, sd), s2) in out.mean.iter_mut().zip(out.std.iter_mut()).zip(&second).take(count) {
            *m /= sum;
            let var = *s2 / sum - *m * *m;
            *sd = if var > T::zero() { var.sqrt() } else { T::zero() };
        }
        Some(out)
    }

    /// What the last frame's image said of the camera's shake, as a
    /// Gaussian likelihood per camera-arm reading: the particles' noise
    /// after the step ([`Self::camera_noise`], the posterior marginal over
    /// the slow state) divided by the prior ([`Self::noise_prior`]), in
    /// information form (`1 / s^2 = 1 / s_post^2 - 1 / s_prior^2`, `mu /
    /// s^2 = mu_post / s_post^2`); a reading where the image added less than
    /// [`MIN_SHAKE_GAIN`] prior precisions gets an infinite deviation. For
    /// other tools under the same camera arm (`multi`): read it from every
    /// tool after its step and before any [`Self::weigh_by_noise`]. `None`
    /// where it would not be one shake seen by this tool alone: no
    /// camera-reading noise, a tracker that is fresh or lost, a last frame
    /// that did not weigh the particles (nothing seen, or outlier
    /// readings), particles already weighed by other tools since
    /// ([`Self::weigh_by_noise`]: their information would come back), and
    /// All Unknowns (its camera-arm errors are its own and its noise their
    /// residual).
    pub fn shake_likelihood(&self) -> Option<CameraNoise<T>> {
        if !self.own_frame_only || self.is_lost() || self.layout.camera_count > 0 {
            return None;
        }
        let (post, prior) = (self.camera_noise()?, self.noise_prior()?);
        let mut out = post;
        let readings = out.mean.iter_mut().zip(out.std.iter_mut()).zip(prior.deviations());
        for ((m, s), p0) in readings.take(post.count) {
            let (p_post, p_prior) = (T::one() / (*s * *s), T::one() / (*p0 * *p0));
            let gain = p_post - p_prior;
            (*m, *s) = if gain > p_prior * T::of(MIN_SHAKE_GAIN) && p_post.is_finite() {
                (*m * p_post / gain, T::one() / gain.sqrt())
            } else {
                (T::zero(), T::of(f64::INFINITY))
            };
        }
        Some(out)
    }

    /// Weighs the particles, after [`Self::step`], by `likelihood`: what
    /// the frames of other tools under the same camera arm say of this
    /// frame's shake (`multi::shake_of_others`), a Gaussian per camera-arm
    /// reading (an infinite deviation for a reading it says nothing of).
    /// Each particle's weight is multiplied by `prod_j N(n_ij; mean_j,
    /// std_j^2)`, `n_i` its camera-reading noise, so its slow state (Lumped
    /// Error, joint errors) gains what the other tools saw through the
    /// noise it was drawn with; then, as at the end of a step, the
    /// particles are re-sampled when the effective sample size falls below
    /// `resample_threshold N` (and moved apart by the regularisation
    /// kernel, `regularize`), and the estimate is made again. Returns the
    /// effective sample size after the weighing.
    ///
    /// Once per frame: `StepError::InvalidNoiseLikelihood`, the tracker
    /// unchanged, when it draws no camera-reading noise, its last step did
    /// not weigh the particles by a frame (nothing seen, outlier readings,
    /// no step yet: its noise is then the prior's and no slow state would
    /// gain), they were weighed by this call since (the other tools'
    /// frames would count twice), or `likelihood` does not fit (its count;
    /// a mean that is not finite; a deviation that is not positive).
    pub fn weigh_by_noise<R: Rng + ?Sized>(&mut self, likelihood: &CameraNoise<T>, rng: &mut R) -> Result<T, StepError> {
        let count = self.layout.noise_count;
        let fits = likelihood.count == count
            && count > 0
            && self.own_frame_only
            && likelihood.means().iter().all(|m| m.is_finite())
            && likelihood.deviations().iter().all(|s| *s > T::zero());
        if !fits {
            return Err(StepError::InvalidNoiseLikelihood);
        }
        let live = self.live();
        let layout = self.layout;
        let parts = self.particles.parts();
        let half = T::of(0.5);
        for (s, w) in parts.states[..live].iter().zip(parts.log_w[..live].iter_mut()) {
            for ((n, m), sd) in layout.noise(&s.errors).iter().zip(likelihood.means()).zip(likelihood.deviations()) {
                // An infinite deviation adds nothing (z = 0).
                let z = (*n - *m) / *sd;
                *w -= z * z * half;
            }
        }
        // The copies move apart as after a step's re-sampling, in the
        // weighed frame's chart (without it the orientation's spread
        // collapsed: measured, results.md). That frame's readings are the
        // last accepted ones.
        let chart = self.scene.robot.chain(0, self.layout.n_b, &self.last_joints);
        let (ess, _) = self.settle(Some(&chart), rng);
        self.own_frame_only = false;
        Ok(ess)
    }
}

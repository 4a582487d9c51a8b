//! The guided walk (`Config::guided_walk`, see `lumped::filter::guide`)
//! changes where a frame's particles are drawn, not what they represent:
//! its importance weights keep the filter's target, the posterior of the
//! motion model and the frame. So one frame weighed from the same prior
//! cloud with and without it gives the same posterior mean, within the
//! Monte Carlo error of the two clouds, and the guided cloud keeps far
//! more effective particles (the reason for it). On the first two frames
//! of sample sequences with an independent simulator's detections, a
//! stationary camera and one on the ECM (whose readings' noise the guide
//! draws too).

use lumped::se3::pose_from_vector;
use lumped::{Config, DhChain, HeapTracker, Mode, Mount};
use lumped_tests::sequence;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

type Host = HeapTracker<f64, DhChain<f64>, 16>;

/// Particles: enough that the plain walk's few effective ones still pin
/// the mean down.
const N: usize = 20_000;

/// One frame's weighted cloud: the Lumped Error's six coordinates and
/// the tracked joint errors per particle, with normalised weights.
struct Cloud {
    states: Vec<Vec<f64>>,
    weights: Vec<f64>,
    ess: f64,
}

impl Cloud {
    fn mean(&self, k: usize) -> f64 {
        self.states.iter().zip(&self.weights).map(|(s, w)| w * s[k]).sum()
    }
    fn std(&self, k: usize) -> f64 {
        let m = self.mean(k);
        self.states.iter().zip(&self.weights).map(|(s, w)| w * (s[k] - m).powi(2)).sum::<f64>().sqrt()
    }
}

/// Frame 0 (the initial draw, weighed and re-sampled), then frame 1 in one
/// update stage, the walk guided or not: the cloud after frame 1 (its
/// weights, or equal weights where it was re-sampled) and frame 1's
/// effective sample size before re-sampling.
///
/// The calibration is recentred on frame 0's true Lumped Error and the
/// initial spread narrowed to a fifth, so that the initial cloud's best
/// particle pairs the frame's points (else the guide stays off, as it
/// does on a real run's first frames: the plain walk converges first).
fn second_frame(stem: &str, mode: Mode, guided: bool) -> Cloud {
    let seq = sequence(stem);
    let mut scene = seq.scene::<f64>().unwrap();
    let truth = pose_from_vector(&seq.frames[0].truth.as_ref().and_then(|t| t.lumped).unwrap());
    match &mut scene.mount {
        Mount::Stationary { camera_from_base } => *camera_from_base *= truth,
        Mount::OnArm(a) => a.camera_base_from_base *= truth,
    }
    let mut config: Config<f64> = seq.config(mode).unwrap();
    config.lumped_init_std = config.lumped_init_std.map(|s| s / 20.0);
    config.guided_walk = guided;
    config.max_stages = 1;
    let cameras = seq.header.cameras.len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut tracker = Host::on_heap(scene, config, N, &mut rng).unwrap();
    let mut ess = 0.0;
    for f in &seq.frames[..2] {
        let frame = f.owned::<f64>(cameras).unwrap();
        ess = frame.with(|fr| tracker.step(fr, &mut rng)).unwrap().effective_particles;
    }
    let mut states = Vec::new();
    let mut log_w = Vec::new();
    for i in 0..N {
        let (lumped, errors, w) = tracker.particle(i).unwrap();
        states.push(lumped.iter().chain(errors).copied().collect::<Vec<_>>());
        log_w.push(w);
    }
    let max = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = log_w.iter().map(|w| (w - max).exp()).sum();
    let weights = log_w.iter().map(|w| (w - max).exp() / sum).collect();
    Cloud { states, weights, ess }
}

fn same_posterior(stem: &str, mode: Mode) {
    let plain = second_frame(stem, mode, false);
    let guided = second_frame(stem, mode, true);
    assert!(
        guided.ess > 3.0 * plain.ess,
        "{stem}: the guide keeps {:.0} effective particles of {N}, the plain walk {:.0}",
        guided.ess,
        plain.ess
    );
    let mut worst_spread: f64 = 0.0;
    for k in 0..plain.states[0].len() {
        // The spreads agree too (a wrong importance ratio keeps the mean
        // near the proposal's and narrows the cloud): the relative error of
        // a standard deviation from n effective particles is 1 / sqrt(2 n).
        let (sa, sb) = (plain.std(k), guided.std(k));
        let spread_tolerance = 4.0 * (0.5 / plain.ess + 0.5 / guided.ess).sqrt();
        worst_spread = worst_spread.max((sb / sa).ln().abs() / spread_tolerance);
        assert!(
            (sb / sa).ln().abs() < spread_tolerance,
            "{stem} {mode:?}, coordinate {k}: posterior spread {sa:.6} (plain walk) against {sb:.6} (guided)"
        );
        let sd = guided.std(k).max(plain.std(k));
        // The two means' Monte Carlo error (a cloud of ESS effective
        // particles), five times.
        let tolerance = 5.0 * sd * (1.0 / plain.ess + 1.0 / guided.ess).sqrt();
        let (a, b) = (plain.mean(k), guided.mean(k));
        assert!(
            (a - b).abs() < tolerance,
            "{stem} {mode:?}, coordinate {k}: posterior mean {a:.6} (plain walk, ESS {:.0}) against {b:.6} (guided, ESS {:.0}), tolerance {tolerance:.6}",
            plain.ess,
            guided.ess
        );
    }
    eprintln!("{stem}: ESS {:.0} (plain) {:.0} (guided); worst spread ratio {worst_spread:.2} of its tolerance", plain.ess, guided.ess);
}

#[test]
fn guided_walk_targets_the_same_posterior_with_more_effective_particles_stationary() {
    same_posterior("psm_stationary_seed1", Mode::LumpedJoints);
}

#[test]
fn guided_walk_targets_the_same_posterior_with_more_effective_particles_camera_on_the_ecm() {
    same_posterior("psm_eye_in_hand_seed1", Mode::LumpedJoints);
}

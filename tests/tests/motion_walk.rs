//! The joint errors' walk grows with their joints' motion
//! (`Config::joint_motion_walk`, see `lumped::filter::motion`), the Lumped
//! Error's with the hidden joints' (`Config::lumped_motion_walk`), and, where
//! the user says the errors are bounded, settles at a spread
//! (`Config::joint_error_spread`): each model against its formula on a
//! cloud of particles, and what it buys against the samples' ground truth
//! (real robot wrist motion; the Baxter hand's backlash).

use lumped::nalgebra::{Point3, Vector3};
use lumped::{
    Camera, CameraObservations, Config, DhChain, DhJoint, Frame, HeapTracker, Intrinsics, JointKind, Kinematics, Link, Mode, Mount,
    PointFeature, Pose, Rig, Scene, ToolModel,
};
use lumped_tests::{converged_error, replay_poses, sequence, CONVERGED};
use lumped_tools::replay::{replay, Options};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const MARKERS: [[f64; 3]; 4] = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005], [-0.01, 0.005, 0.01]];

/// Three revolute joints, markers on the last link, one camera 0.2 m away;
/// n_b = 1, so Lumped Error + Observable Joints tracks readings 1 and 2.
fn scene() -> (Scene<f64, DhChain<f64>>, Intrinsics<f64>) {
    let row = |alpha, a| DhJoint { kind: JointKind::Revolute, alpha, a, theta: 0.0, d: 0.0, offset: 0.0 };
    let half_pi = core::f64::consts::FRAC_PI_2;
    let robot = DhChain::new(&[row(0.0, 0.0), row(half_pi, 0.03), row(-half_pi, 0.02)]).unwrap();
    let mut model = ToolModel::new();
    for p in MARKERS {
        model.add_point(PointFeature { link: Link::Frame(3), position: Vector3::from(p) }).unwrap();
    }
    let k = Intrinsics { width: 640.0, height: 480.0, fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
    let mut rig = Rig::new();
    rig.add(Camera { intrinsics: k, camera_from_rig: Pose::identity() }).unwrap();
    let mount = Mount::Stationary { camera_from_base: Pose::translation(-0.04, 0.0, 0.2) };
    (Scene { robot, model, rig, mount, n_b: 1 }, k)
}

/// Particles in the tracker, and the tool's pose they start from.
const N: usize = 4000;
const Q0: [f64; 3] = [0.1, 0.3, -0.2];
type Tracker = HeapTracker<f64, DhChain<f64>, 16>;

/// A tracker of [`N`] particles on [`scene`] with `edit`ed settings (joint
/// errors drawn over `(-0.004, 0.004)`, walking 0.001 per frame), after a
/// first frame that shows the tool at [`Q0`] (a fresh tracker keeps its
/// initial draw until one does).
fn started(seed: u64, edit: impl FnOnce(&mut Config<f64>)) -> (Tracker, Xoshiro256PlusPlus) {
    started_at(1, seed, edit)
}

/// [`started`] with the scene's n_b set to `n_b`.
fn started_at(n_b: usize, seed: u64, edit: impl FnOnce(&mut Config<f64>)) -> (Tracker, Xoshiro256PlusPlus) {
    let (mut scene, k) = scene();
    scene.n_b = n_b;
    let mut config = Config::paper_dvrk(Mode::LumpedJoints);
    config.joint_init_halfwidth = [0.004; 3].into_iter().collect();
    config.joint_walk_std = [0.001; 3].into_iter().collect();
    edit(&mut config);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut tracker = Tracker::on_heap(scene.clone(), config, N, &mut rng).unwrap();
    let link = scene.robot.link_pose(0, Link::Frame(3), &Q0).unwrap();
    let truth = Pose::translation(-0.04, 0.0, 0.2);
    let seen = MARKERS.map(|p| k.project(&(truth * link * Point3::from(p))).unwrap());
    let cams = [CameraObservations { points: &seen, ..Default::default() }];
    tracker.step(&Frame { joints: &Q0, cameras: &cams, ..Default::default() }, &mut rng).unwrap();
    (tracker, rng)
}

/// Every particle's tracked joint errors.
fn errors(t: &Tracker) -> Vec<Vec<f64>> {
    (0..N).map(|i| t.particle(i).unwrap().1.to_vec()).collect()
}

/// Each tracked joint error's change over one frame without detections
/// (prediction only), per particle, when reading 1 moves by `dq` and
/// reading 2 stays: the standard deviations of the two changes.
fn walk_spread(motion_walk: f64, dq: f64) -> [f64; 2] {
    let (mut tracker, mut rng) = started(11, |c| c.joint_motion_walk = motion_walk);
    let before = errors(&tracker);
    // Nothing seen: the particles only predict, and are not re-sampled
    // (their weights do not change), so particle i is the same slot.
    let q1 = [Q0[0], Q0[1] + dq, Q0[2]];
    let d = tracker.step(&Frame { joints: &q1, cameras: &[], ..Default::default() }, &mut rng).unwrap();
    assert!(!d.resampled);
    let after = errors(&tracker);
    let spread = |j: usize| {
        let steps: Vec<f64> = before.iter().zip(&after).map(|(b, a)| a[j] - b[j]).collect();
        let mean = steps.iter().sum::<f64>() / N as f64;
        let var = steps.iter().map(|s| (s - mean) * (s - mean)).sum::<f64>() / (N - 1) as f64;
        // A zero-mean walk: the mean within 4 standard errors of 0.
        assert!(mean.abs() < 4.0 * (var / N as f64).sqrt(), "joint {j}: mean step {mean}");
        var.sqrt()
    };
    [spread(0), spread(1)]
}

#[test]
fn a_moving_joint_walks_by_the_formula_and_a_still_one_as_the_paper() {
    // sqrt(0.001^2 + (0.05 * 0.2)^2) = 0.010050 for the joint that moved;
    // 0.001 for the one that did not; with 4000 particles the sample
    // deviation is within about 1.1% (one standard error) of its value.
    let [moved, still] = walk_spread(0.05, 0.2);
    let expected = (0.001f64.powi(2) + (0.05f64 * 0.2).powi(2)).sqrt();
    assert!((moved / expected - 1.0).abs() < 0.05, "moved joint: {moved} vs {expected}");
    assert!((still / 0.001 - 1.0).abs() < 0.05, "still joint: {still}");
    // 0 is the paper's walk: the same deviation whether the joint moved or not.
    let [moved, still] = walk_spread(0.0, 0.2);
    assert!((moved / 0.001 - 1.0).abs() < 0.05 && (still / 0.001 - 1.0).abs() < 0.05, "{moved} {still}");
}

/// The converged error (mm) per seed of Lumped Error + Observable Joints on
/// a sample, with the header's settings and `motion_walk` for the walk.
fn positions(stem: &str, motion_walk: Option<f64>, seeds: std::ops::Range<u64>) -> Vec<f64> {
    positions_with(stem, |f| {
        if let Some(m) = motion_walk {
            f.joint_motion_walk = Some(m);
        }
    }, seeds)
}

/// [`positions`] with the header's filter settings `edit`ed.
fn positions_with(stem: &str, edit: impl FnOnce(&mut lumped_tools::format::FilterDesc), seeds: std::ops::Range<u64>) -> Vec<f64> {
    let mut seq = sequence(stem);
    edit(seq.header.filter.get_or_insert_with(Default::default));
    seeds
        .map(|seed| {
            let r = replay(&seq, Options { mode: Mode::LumpedJoints, particles: None, seed, single_precision: false, threads: 1 }).unwrap();
            converged_error(&seq, &replay_poses(&r), CONVERGED).0 * 1e3
        })
        .collect()
}

#[test]
fn the_motion_walk_follows_fast_real_wrist_motion() {
    // psm_fast_wrist_seed4: joint paths recorded on a real dVRK, the wrist
    // moving up to 0.08 rad per frame, its errors growing with cable
    // stretch. The paper's walk (0) lags the wrist-pitch error by tens of
    // frames; the default follows it. Measured over seeds 0-9 (mm): the
    // paper's walk 0.30-1.21, mean 0.73; the default 0.16-0.91, mean 0.53.
    // The seeds split in two groups (about 0.2-0.4 and 0.7-0.9 mm with the
    // default), so the mean, not a median of few seeds, is compared.
    let paper = positions("psm_fast_wrist_seed4", Some(0.0), 0..10);
    let default = positions("psm_fast_wrist_seed4", None, 0..10);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (p, d) = (mean(&paper), mean(&default));
    assert!(d < 0.85 * p, "mean position: default {d:.2} mm, paper's walk {p:.2} mm");
    assert!(lumped_tests::worst(&default) < lumped_tests::worst(&paper), "worst seed: default {default:.2?}, paper's walk {paper:.2?}");
}

/// The deviation of each tracked joint error over the particles after
/// `frames` more frames, from the initial uniform draw over `(-h, h)`, h =
/// 0.004, walk 0.001 per frame: frames without detections (prediction
/// only) or, `weighing`, frames whose only detection is far from every
/// marker (every particle equally likely: weighed, never re-sampled).
fn errors_after(spread: f64, frames: usize, weighing: bool) -> [f64; 2] {
    let (mut tracker, mut rng) = started(5, |c| {
        c.joint_error_spread = spread;
        c.lost_after = u16::MAX;
    });
    let far = [[5.0, 5.0]];
    let cams = [CameraObservations { points: &far, ..Default::default() }];
    let cams: &[CameraObservations<'_, f64>] = if weighing { &cams } else { &[] };
    for _ in 0..frames {
        let d = tracker.step(&Frame { joints: &Q0, cameras: cams, ..Default::default() }, &mut rng).unwrap();
        assert_eq!((d.updated, d.resampled), (weighing, false));
    }
    let e = errors(&tracker);
    let sd = |j: usize| {
        let mean = e.iter().map(|x| x[j]).sum::<f64>() / N as f64;
        (e.iter().map(|x| (x[j] - mean) * (x[j] - mean)).sum::<f64>() / (N - 1) as f64).sqrt()
    };
    [sd(0), sd(1)]
}

#[test]
fn bounded_errors_settle_at_their_spread_and_unbounded_ones_keep_spreading() {
    // AR(1) theory, independent of the code: e_t = rho e_{t-1} + z_t with
    // rho^2 = 1 - q / s^2 has var_t = s^2 + rho^(2t) (var_0 - s^2); the
    // paper's walk (no pull) var_0 + t q. The first frame re-samples the
    // initial uniform draw, so var_0 is about h^2 / 3 (checked below), and
    // 4000 particles give each deviation within about 2% (two standard
    // errors) of its value.
    let (h, q, t) = (0.004f64, 0.001f64 * 0.001, 400usize);
    let var0 = errors_after(0.0, 0, false).map(|x| x * x);
    for v in var0 {
        assert!((v.sqrt() / (h / 3f64.sqrt()) - 1.0).abs() < 0.1, "initial deviation {}", v.sqrt());
    }
    let expect = |c: f64, var0: f64, frames: usize| {
        let s2 = (c * h) * (c * h);
        let rho2 = 1.0 - q / s2;
        (s2 + rho2.powi(frames as i32) * (var0 - s2)).sqrt()
    };
    for c in [0.577, 2.0] {
        let got = errors_after(c, t, false);
        for (g, v0) in got.iter().zip(var0) {
            let e = expect(c, v0, t);
            assert!((g / e - 1.0).abs() < 0.05, "spread {c}: deviation {g} against {e}");
        }
    }
    // The same pull in a frame's weighing pass (its walk): a strong one
    // (spread 0.3, rho^2 = 0.31) settles within 12 frames.
    let got = errors_after(0.3, 12, true);
    for (g, v0) in got.iter().zip(var0) {
        let e = expect(0.3, v0, 12);
        assert!((g / e - 1.0).abs() < 0.05, "weighing, spread 0.3: deviation {g} against {e}");
    }
    // Without the pull the same frames leave the errors 2.5 (spread 2) to
    // 9 (spread 0.577) times as wide.
    let free = errors_after(0.0, t, false);
    for (g, v0) in free.iter().zip(var0) {
        let e = (v0 + t as f64 * q).sqrt();
        assert!((g / e - 1.0).abs() < 0.05, "unbounded: deviation {g} against {e}");
    }
}

#[test]
fn bounded_errors_keep_the_baxter_hand_no_worse_than_its_calibration() {
    // baxter_keypoints_seed1: the hand roll (the observable joint) carries
    // backlash, which the keypoints barely see; unbounded, its tracked
    // error drifts and the Lumped Error turns the hand to make up for it.
    // Measured over seeds 0-9 (deg, worst seed of the median orientation
    // error over frames 100-139): unbounded 0.72, calibration only 0.71;
    // with the spread at the initial draw's deviation (0.577) 0.56.
    let seq = sequence("baxter_keypoints_seed1");
    let calibration = converged_error(&seq, &lumped_tests::calibration_only(&seq), CONVERGED).1.to_degrees();
    let orientations = |spread: Option<f64>| -> Vec<f64> {
        let mut seq = sequence("baxter_keypoints_seed1");
        seq.header.filter.get_or_insert_with(Default::default).joint_error_spread = spread;
        (0..10)
            .map(|seed| {
                let r = replay(&seq, Options { mode: Mode::LumpedJoints, particles: None, seed, single_precision: false, threads: 1 }).unwrap();
                converged_error(&seq, &replay_poses(&r), CONVERGED).1.to_degrees()
            })
            .collect()
    };
    let bounded = orientations(Some(0.577));
    let free = orientations(None);
    let (b, f) = (lumped_tests::worst(&bounded), lumped_tests::worst(&free));
    assert!(b < 0.9 * calibration, "worst orientation bounded {b:.2} deg, calibration only {calibration:.2}: {bounded:.2?}");
    assert!(b < 0.9 * f, "worst orientation bounded {b:.2} deg, unbounded {f:.2}");
}

/// The mean square over the particles of how far the Lumped Error's walk
/// moves the origin of frame n_b = 2 over one frame without detections
/// (prediction only) in which reading 0 (hidden) moves by `dq`, at
/// `lumped_motion_walk` `kappa`: `T_L,after M' 0 - T_L,before M' 0`, `M'`
/// frame 2 at the new readings. A rotation step of the walk leaves that
/// origin where it is, so this is the translation walk's variance summed
/// over the three axes.
fn frame_origin_spread(kappa: f64, dq: f64) -> (f64, Vec<f64>) {
    let (mut tracker, mut rng) = started_at(2, 3, |c| c.lumped_motion_walk = kappa);
    let lumped = |t: &Tracker| -> Vec<Pose<f64>> {
        (0..N)
            .map(|i| {
                let l = t.particle(i).unwrap().0;
                let r = lumped::nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(l[0], l[1], l[2]));
                Pose::from_parts(lumped::nalgebra::Translation3::new(l[3], l[4], l[5]), r)
            })
            .collect()
    };
    let before = lumped(&tracker);
    let q1 = [Q0[0] + dq, Q0[1], Q0[2]];
    let d = tracker.step(&Frame { joints: &q1, cameras: &[], ..Default::default() }, &mut rng).unwrap();
    assert!(!d.resampled);
    let after = lumped(&tracker);
    let origin = tracker.scene().robot.chain(0, 2, &q1) * Point3::origin();
    let squares: Vec<f64> = before.iter().zip(&after).map(|(b, a)| (a * origin - b * origin).norm_squared()).collect();
    (squares.iter().sum::<f64>() / N as f64, squares)
}

#[test]
fn the_lumped_walk_grows_by_the_hidden_joints_lever_arm() {
    // The lever arm from the chain alone, by a finite difference
    // independent of the code's error transforms: moving reading 0 by e
    // turns FK_2 into FK_2 X(e), and the translation of X(e) / e is how
    // far frame 2's origin moves per unit of joint 0's error, in frame 2.
    let (scene, _) = scene();
    let q1 = [Q0[0] + 0.2, Q0[1], Q0[2]];
    let e = 1e-7;
    let moved = [q1[0] + e, q1[1], q1[2]];
    let x = (scene.robot.chain(0, 2, &q1).inverse() * scene.robot.chain(0, 2, &moved)).translation.vector / e;
    assert!(x.norm() > 0.02, "frame 2 sits off joint 0's axis: {x}");
    // The paper's walk: 0.25 mm per axis (Config::paper_dvrk), three axes.
    let walk = 3.0 * 0.25e-3f64.powi(2);
    let (kappa, dq) = (0.5, 0.2);
    let expected = walk + (kappa * dq * x.norm()).powi(2);
    let (got, squares) = frame_origin_spread(kappa, dq);
    // The mean of 4000 squares, most of the variance on one axis: about
    // 2.3% standard error; 8% is 3.5 of them.
    assert!((got / expected - 1.0).abs() < 0.08, "mean square {got:.3e} m^2 against {expected:.3e}");
    assert!(squares.iter().all(|s| s.is_finite()));
    // 0, the default, is the paper's walk whatever the hidden joints do.
    let (got, _) = frame_origin_spread(0.0, dq);
    assert!((got / walk - 1.0).abs() < 0.08, "paper's walk: {got:.3e} m^2 against {walk:.3e}");
}

#[test]
fn the_lumped_motion_walk_takes_the_stereo_depth_lag_away() {
    // psm_stationary_hard_seed3: a stationary stereo endoscope (5 mm
    // baseline) over a PSM whose hidden joints' errors grow with cable
    // stretch. At the header's walk the estimate lags their drift in depth.
    // Measured over seeds 0-9 (mm, median over frames 100-139): unset
    // 0.21-0.32, median 0.25; at 0.15 0.13-0.23, median 0.14.
    let unset = positions_with("psm_stationary_hard_seed3", |_| {}, 0..5);
    let set = positions_with("psm_stationary_hard_seed3", |f| f.lumped_motion_walk = Some(0.15), 0..5);
    assert!(lumped_tools::evaluate::median(set.clone()) < 0.2, "median with 0.15: {set:.2?} mm");
    assert!(lumped_tests::worst(&set) < 0.8 * lumped_tests::worst(&unset), "worst seed: 0.15 {set:.2?}, unset {unset:.2?}");
}

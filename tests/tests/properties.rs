//! Property tests (proptest): laws that must hold for *every* input of a
//! class, checked on random ones; about 11,000 cases per run in all (the
//! `cases` of each block below).
//!
//! Each law comes from outside the code under test: group identities of
//! SE(3), the paper's eq:result_of_lump_proof (Claim 1) on random chains and
//! splits, what systematic resampling guarantees, that a weighted mean lies
//! in its points' hull, that an encoding decodes to what was written, and
//! the step's contract (a refused frame leaves the tracker as it was), the
//! several-tools routing rule as `lumped::multi` states it.

use lumped::blob::Blob;
use lumped::filter::observation::points;
use lumped::filter::resample::systematic;
use lumped::lumped::lump_transform;
use lumped::nalgebra::{Point3, Vector3};
use lumped::se3::{pose_from_rows, pose_from_vector, rows_from_pose, so3_exp, so3_log, vector_from_pose, Pose};
use lumped::{DhChain, DhJoint, Frame, JointKind, Kinematics, Link, Mode, Tracker};
use lumped_tests::sequence;
use lumped_tools::format::{FrameDesc, KeypointDet};
use proptest::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn pose_close(a: &Pose<f64>, b: &Pose<f64>, tol: f64) -> bool {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max() < tol
}

/// A rotation vector with angle below pi - 1e-3 (where the logarithm is
/// unique) and a translation within a metre.
fn twist() -> impl Strategy<Value = [f64; 6]> {
    (prop::array::uniform3(-1.0..1.0f64), 0.0..(std::f64::consts::PI - 1e-3), prop::array::uniform3(-1.0..1.0f64)).prop_map(
        |(axis, angle, t)| {
            let v = Vector3::from(axis);
            let w = if v.norm() > 1e-6 { v.normalize() * angle } else { Vector3::zeros() };
            [w.x, w.y, w.z, t[0], t[1], t[2]]
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// log(exp(w)) = w below pi, exp and the pose vector form invert each
    /// other, and the 4x4 row form round-trips.
    #[test]
    fn se3_exp_and_log_invert_each_other(x in twist()) {
        let w = Vector3::new(x[0], x[1], x[2]);
        prop_assert!((so3_log(&so3_exp(&w)) - w).norm() < 1e-9);
        let p = pose_from_vector(&x);
        let back = vector_from_pose(&p);
        prop_assert!(x.iter().zip(&back).all(|(a, b)| (a - b).abs() < 1e-9), "{x:?} -> {back:?}");
        let rows = pose_from_rows(&rows_from_pose(&p)).unwrap();
        prop_assert!(pose_close(&rows, &p, 1e-12));
        // A group law: (a b)^-1 = b^-1 a^-1, through the vector form.
        let q = pose_from_vector(&[x[3], x[4], x[5], x[0], x[1], x[2]]);
        prop_assert!(pose_close(&(p * q).inverse(), &(q.inverse() * p.inverse()), 1e-12));
    }
}

/// A random serial chain: 4-7 joints of random kind and DH parameters.
fn dh_chain() -> impl Strategy<Value = Vec<DhJoint<f64>>> {
    let joint = (any::<bool>(), -3.0..3.0f64, -0.3..0.3f64, -3.0..3.0f64, -0.3..0.3f64, -0.5..0.5f64).prop_map(
        |(prismatic, alpha, a, theta, d, offset)| DhJoint {
            kind: if prismatic { JointKind::Prismatic } else { JointKind::Revolute },
            alpha,
            a,
            theta,
            d,
            offset,
        },
    );
    prop::collection::vec(joint, 4..=7)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    /// Claim 1 (eq:result_of_lump_proof) on any chain and split: the
    /// reading errors of joints 1..n_b, in any fraction beta, are one
    /// rigid transform in front of the chain, so every link from n_b on
    /// is where the true chain puts it.
    #[test]
    fn claim1_lumps_the_first_joints_errors_on_any_chain(
        rows in dh_chain(),
        split in 1usize..7,
        seeds in prop::collection::vec((-1.0..1.0f64, -0.05..0.05f64, -1.0..2.0f64), 7),
        point in prop::array::uniform3(-0.05..0.05f64),
    ) {
        let k: DhChain<f64> = DhChain::new(&rows).unwrap();
        let n = k.joint_count();
        let n_b = split.min(n - 1);
        let q: Vec<f64> = seeds.iter().take(n).map(|s| s.0).collect();
        let e: Vec<f64> = seeds.iter().take(n).map(|s| s.1).collect();
        let beta: Vec<f64> = seeds.iter().take(n).map(|s| s.2).collect();
        let truth: Vec<f64> = q.iter().zip(&e).map(|(a, b)| a + b).collect();
        // Joints before n_b read q + beta e, the rest their true value.
        let partial: Vec<f64> = (0..n).map(|i| if i < n_b { q[i] + beta[i] * e[i] } else { truth[i] }).collect();
        let lump = lump_transform(&k, n_b, &q, &e, &beta);
        for link in n_b..=n {
            let want = k.link_pose(0, Link::Frame(link as u8), &truth).unwrap();
            let got = lump * k.link_pose(0, Link::Frame(link as u8), &partial).unwrap();
            let p = Point3::from(point);
            prop_assert!((want * p - got * p).norm() < 1e-9, "link {link} of {n}, n_b {n_b}");
        }
    }

    /// Greedy association does not depend on the order of the detections
    /// or of the model points, and associates at most min(detections,
    /// model points) pairs.
    #[test]
    fn association_ignores_the_order_of_detections_and_model_points(
        dets in prop::collection::vec(prop::array::uniform2(0.0..60.0f64), 0..12),
        model in prop::collection::vec(prop::option::weighted(0.9, prop::array::uniform2(0.0..60.0f64)), 0..12),
        rotate_d in 0usize..12,
        rotate_m in 0usize..12,
    ) {
        let (gamma, gate) = (0.15, 3.75);
        let a = points(gamma, gate, &dets, &model);
        let (mut d2, mut m2) = (dets.clone(), model.clone());
        d2.reverse();
        m2.reverse();
        if !d2.is_empty() { let r = rotate_d % d2.len(); d2.rotate_left(r); }
        if !m2.is_empty() { let r = rotate_m % m2.len(); m2.rotate_left(r); }
        let b = points(gamma, gate, &d2, &m2);
        prop_assert_eq!(a.associated, b.associated);
        prop_assert!((a.log_likelihood - b.log_likelihood).abs() < 1e-9);
        prop_assert!(a.associated <= dets.len().min(model.iter().flatten().count()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Systematic resampling gives particle i floor(N w_i) or ceil(N w_i)
    /// copies (w normalised), N in all, and a particle with a copy keeps
    /// its own slot (what lets the tracker copy in place).
    #[test]
    fn systematic_resampling_gives_each_particle_its_share(
        log_w in prop::collection::vec(-30.0..0.0f64, 1..300),
        u in 1e-9..1.0f64,
    ) {
        let n = log_w.len();
        let sum: f64 = log_w.iter().map(|l| l.exp()).sum();
        let mut ancestor = vec![0u32; n];
        systematic(&log_w, sum, u, &mut ancestor);
        let mut copies = vec![0usize; n];
        for &a in &ancestor {
            prop_assert!((a as usize) < n);
            copies[a as usize] += 1;
        }
        for (i, (c, l)) in copies.iter().zip(&log_w).enumerate() {
            let share = n as f64 * l.exp() / sum;
            prop_assert!((*c as f64) >= (share - 1e-9).floor() && (*c as f64) <= (share + 1e-9).ceil(), "particle {i}: {c} copies for share {share}");
            if *c > 0 {
                prop_assert_eq!(ancestor[i] as usize, i);
            }
        }
    }
}

/// Random frames for the stationary sample's scene: readings near the
/// sample's, up to 10 points, 6 lines and 4 keypoints per camera,
/// increasing times.
fn frames() -> impl Strategy<Value = Vec<FrameDesc>> {
    let keypoint = (0u32..20, 0.0..540.0f64, 0.0..540.0f64, 0.0..=1.0f64).prop_map(|(id, u, v, confidence)| KeypointDet { id, u, v, confidence });
    let frame = (
        prop::collection::vec(-0.3..0.3f64, 7),
        prop::collection::vec(prop::collection::vec(prop::array::uniform2(0.0..540.0f64), 0..10), 2),
        prop::collection::vec(prop::collection::vec((-400.0..400.0f64, 0.0..std::f64::consts::PI).prop_map(|(r, p)| [r, p]), 0..6), 2),
        prop::collection::vec(prop::collection::vec(keypoint, 0..4), 2),
        0.001..0.1f64,
    );
    prop::collection::vec(frame, 1..8).prop_map(|fs| {
        let base = sequence("psm_stationary_seed1").frames[0].joints.clone();
        let mut t = 0.0;
        fs.into_iter()
            .map(|(dq, points, edges, keypoints, dt)| {
                t += dt;
                FrameDesc {
                    t,
                    joints: base.iter().zip(&dq).map(|(q, d)| q + d * 0.1).collect(),
                    camera_joints: vec![],
                    points,
                    edges,
                    keypoints,
                    truth: None,
                }
            })
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// The flash encoding decodes to the frames that were written (at f32,
    /// the firmware's precision).
    #[test]
    fn blob_decodes_to_the_frames_written(fs in frames()) {
        let mut seq = sequence("psm_stationary_seed1");
        seq.frames = fs.clone();
        let bytes = lumped_tools::blob::encode(&seq, Mode::LumpedJoints, 64, 1, fs.len()).unwrap();
        let blob = Blob::parse(&bytes).unwrap();
        prop_assert_eq!(blob.frame_count(), fs.len());
        for (got, want) in blob.frames::<f32>().zip(&fs) {
            let got = got.unwrap();
            let f32s = |v: &[f64]| v.iter().map(|x| *x as f32).collect::<Vec<_>>();
            prop_assert_eq!(&got.joints[..], &f32s(&want.joints)[..]);
            for c in 0..2 {
                let p: Vec<[f32; 2]> = want.points[c].iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
                let e: Vec<[f32; 2]> = want.edges[c].iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
                let k: Vec<(u32, [f32; 3])> =
                    want.keypoints[c].iter().map(|k| (k.id, [k.u as f32, k.v as f32, k.confidence as f32])).collect();
                let got_k: Vec<(u32, [f32; 3])> =
                    got.cameras[c].keypoints.iter().map(|k| (k.id, [k.uv[0], k.uv[1], k.confidence])).collect();
                prop_assert_eq!(&got.cameras[c].points[..], &p[..]);
                prop_assert_eq!(&got.cameras[c].edges[..], &e[..]);
                prop_assert_eq!(got_k, k);
            }
            prop_assert_eq!(got.time, Some(want.t));
        }
    }
}

type Small = Tracker<f64, DhChain<f64>, 64, 16>;

/// A 64-particle tracker on the stationary sample, after `warm` frames.
fn warmed(seed: u64, warm: usize) -> (Box<Small>, Xoshiro256PlusPlus) {
    let seq = sequence("psm_stationary_seed1");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut t = Box::new(Small::with_particles(seq.scene().unwrap(), seq.config(Mode::LumpedJoints).unwrap(), 64, &mut rng).unwrap());
    for f in &seq.frames[..warm] {
        let input = f.owned::<f64>(2).unwrap();
        let obs = input.observations();
        t.step(&Frame { joints: &input.joints, camera_joints: &input.camera_joints, cameras: &obs, time: input.time }, &mut rng).unwrap();
    }
    (t, rng)
}

/// What a refused frame is made of: a non-finite reading, a reading
/// missing or extra, or a time not after the last frame's.
#[derive(Debug, Clone)]
enum Bad {
    NonFinite(usize, f64),
    Count(bool),
    TimeBack(f64),
}

fn bad() -> impl Strategy<Value = Bad> {
    prop_oneof![
        (0usize..7, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]).prop_map(|(i, x)| Bad::NonFinite(i, x)),
        any::<bool>().prop_map(Bad::Count),
        (0.0..10.0f64).prop_map(Bad::TimeBack),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    /// A refused frame leaves the tracker as it was: stepping on from there
    /// gives bit for bit what a tracker that never saw it gives.
    #[test]
    fn a_refused_frame_leaves_the_tracker_as_it_was(seed in 0u64..1000, warm in 1usize..6, what in bad()) {
        let seq = sequence("psm_stationary_seed1");
        let (mut a, mut rng_a) = warmed(seed, warm);
        let (mut b, mut rng_b) = warmed(seed, warm);
        let next = &seq.frames[warm];
        let input = next.owned::<f64>(2).unwrap();
        let mut joints = input.joints.to_vec();
        let mut time = input.time;
        match what {
            Bad::NonFinite(i, x) => joints[i] = x,
            Bad::Count(true) => joints.push(0.0),
            Bad::Count(false) => { joints.pop(); }
            Bad::TimeBack(dt) => time = Some(seq.frames[warm - 1].t - dt),
        }
        let obs = input.observations();
        let refused = a.step(&Frame { joints: &joints, camera_joints: &[], cameras: &obs, time }, &mut rng_a.clone());
        prop_assert!(refused.is_err(), "{what:?} was accepted");
        for f in &seq.frames[warm..warm + 3] {
            let input = f.owned::<f64>(2).unwrap();
            let obs = input.observations();
            let frame = Frame { joints: &input.joints, camera_joints: &input.camera_joints, cameras: &obs, time: input.time };
            a.step(&frame, &mut rng_a).unwrap();
            b.step(&frame, &mut rng_b).unwrap();
            prop_assert_eq!(a.estimate().lumped, b.estimate().lumped);
            prop_assert_eq!(a.estimate().errors, b.estimate().errors);
        }
    }

    /// The estimate's translation and joint errors are weighted means, so
    /// they lie in the box the particles span (stationary camera: the
    /// reported Lumped Error is the particles' own).
    #[test]
    fn the_estimate_lies_in_the_particles_hull(seed in 0u64..1000, warm in 1usize..8) {
        let (t, _) = warmed(seed, warm);
        let est = t.estimate();
        let k = est.error_count;
        let mut lo = vec![f64::INFINITY; 3 + k];
        let mut hi = vec![f64::NEG_INFINITY; 3 + k];
        for i in 0..t.particle_count() {
            let (x, e, _) = t.particle(i).unwrap();
            for (j, v) in x[3..].iter().chain(e.iter()).enumerate() {
                lo[j] = lo[j].min(*v);
                hi[j] = hi[j].max(*v);
            }
        }
        for (j, v) in est.lumped[3..].iter().chain(est.errors[..k].iter()).enumerate() {
            let slack = 1e-12 * (1.0 + hi[j].abs().max(lo[j].abs()));
            prop_assert!(*v >= lo[j] - slack && *v <= hi[j] + slack, "coordinate {j}: {v} outside [{}, {}]", lo[j], hi[j]);
        }
    }
}

/// Per tool its expected pixels; the detections; per tool whether it is tracking.
type RoutingCase = (Vec<Vec<[f64; 2]>>, Vec<[f64; 2]>, Vec<bool>);

/// Up to 4 tools' expected pixels and up to 12 detections, on a 60 x 60 px
/// patch so that gates (5 px) overlap often.
fn routing_case() -> impl Strategy<Value = RoutingCase> {
    let pixel = || prop::array::uniform2(0.0..60.0f64);
    (
        prop::collection::vec(prop::collection::vec(pixel(), 0..5), 1..5),
        prop::collection::vec(pixel(), 0..12),
        prop::collection::vec(any::<bool>(), 4),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// The routing rule as stated (lumped::multi), checked pair by pair
    /// against the gate computed here: a detection goes to exactly the
    /// tracking tools with an expected point within the gate radius of it,
    /// or to every tool when there is none; and a tool's frame is its own
    /// detections followed by the routed ones in their order.
    #[test]
    fn routing_gives_each_detection_to_the_tools_that_explain_it(case in routing_case()) {
        use lumped::multi::{tool_frame, Expected, Gate, Routes};
        use lumped::CameraObservations;
        let (tools, dets, tracking) = case;
        let gate = Gate::of(&lumped::Config::<f64>::paper_dvrk(Mode::Lumped));
        let shared = [CameraObservations { points: &dets, edges: &[], keypoints: &[] }];
        let routes = Routes::by_estimates(&shared, tools.len(), |_, t| {
            tracking[t].then(|| {
                let mut e = Expected::nothing(gate);
                for p in &tools[t] {
                    e.points.push(*p).unwrap();
                }
                e
            })
        });
        for (i, d) in dets.iter().enumerate() {
            let near = |t: usize| tracking[t] && tools[t].iter().any(|p| gate.point_gamma * ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2)) <= gate.point_max_cost);
            let any = (0..tools.len()).any(near);
            for t in 0..tools.len() {
                prop_assert_eq!(routes.takes(0, 0, i, t), near(t) || !any, "detection {} tool {}", i, t);
            }
        }
        let own_points = [[1.0, 2.0]];
        let own_cams = [CameraObservations { points: &own_points, edges: &[], keypoints: &[] }];
        let own = Frame { joints: &[0.1], camera_joints: &[], cameras: &own_cams, time: None };
        for t in 0..tools.len() {
            let f = tool_frame(&own, &shared, &routes, t).unwrap();
            let want: Vec<[f64; 2]> = own_points.iter().copied().chain(dets.iter().enumerate().filter(|(i, _)| routes.takes(0, 0, *i, t)).map(|(_, d)| *d)).collect();
            prop_assert_eq!(f.cameras[0].points.to_vec(), want);
            prop_assert_eq!(&f.joints[..], &[0.1][..]);
        }
    }
}

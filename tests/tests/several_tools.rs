//! Several tools under one camera (issue 16, part 1): the version 2
//! sequence format, the two-PSM scene, the router and the replay of
//! several trackers.

use lumped::lumped::camera_from_end_effector;
use lumped::multi::{Expected, Gate, Routes};
use lumped::CameraObservations;
use lumped::se3::pose_from_vector;
use lumped::Mode;
use lumped_tests::{calibration_only, pose_error, rows, sequence};
use lumped_tools::format::Sequence;
use lumped_tools::multi::{MultiFrame, MultiHeader, MultiSequence, ToolFrame, ToolHeader};
use lumped_tools::multi_replay::{replay_multi, tool_errors, tool_sequence, Together};
use lumped_tools::replay::{replay, Options};
use lumped_tools::sim::dvrk::Params;
use lumped_tools::sim::two_psm;

/// A version 1 sequence as a version 2 one with a single tool: every
/// detection unlabelled, or (`labelled`) every detection the tool's.
fn as_version_2(seq: &Sequence, labelled: bool) -> MultiSequence {
    let h = &seq.header;
    let header = MultiHeader {
        format: h.format.clone(),
        version: 2,
        cameras: h.cameras.clone(),
        camera_arm: h.camera_arm.clone(),
        tools: vec![ToolHeader {
            name: "only".into(),
            robot: h.robot.clone(),
            n_b: h.n_b,
            camera_from_base: h.camera_from_base,
            camera_base_from_base: h.camera_base_from_base,
            filter: h.filter.clone(),
        }],
    };
    let frames = seq
        .frames
        .iter()
        .map(|f| {
            let mut tool = ToolFrame { joints: f.joints.clone(), keypoints: f.keypoints.clone(), truth: f.truth.clone(), ..ToolFrame::default() };
            let mut frame = MultiFrame { t: f.t, camera_joints: f.camera_joints.clone(), ..MultiFrame::default() };
            if labelled {
                (tool.points, tool.edges) = (f.points.clone(), f.edges.clone());
            } else {
                (frame.points, frame.edges) = (f.points.clone(), f.edges.clone());
            }
            frame.tools.push(tool);
            frame
        })
        .collect();
    MultiSequence { header, frames }
}

#[test]
fn one_tool_in_version_2_replays_as_version_1() {
    // The version 2 reader, the per-tool view and the tool seeds against
    // the version 1 replay of the same sample: the same estimates, bit for
    // bit, whether the detections are labelled or not (one tool explains
    // or gets every detection).
    for stem in ["psm_stationary_seed1", "psm_eye_in_hand_seed1", "baxter_keypoints_seed1"] {
        let seq = sequence(stem);
        let opts = Options { mode: Mode::LumpedJoints, particles: Some(300), seed: 5, ..Options::default() };
        let one = replay(&seq, opts).unwrap();
        for labelled in [false, true] {
            let v2 = MultiSequence::parse(&as_version_2(&seq, labelled).to_jsonl()).unwrap();
            let multi = replay_multi(&v2, opts, Together::ROUTED).unwrap();
            assert_eq!(multi.lines.len(), one.estimates.len());
            for (i, (m, e)) in multi.lines.iter().zip(&one.estimates).enumerate() {
                let m = &m.tools[0];
                assert_eq!((m.lumped, &m.joint_errors, m.camera_from_end_effector), (e.lumped, &e.joint_errors, e.camera_from_end_effector), "{stem} frame {i}");
            }
        }
    }
}

#[test]
fn version_2_errors_name_the_tool_and_field() {
    let seq = two_psm::simulate(&Params::paper(), false, 1, 3);
    let text = seq.to_jsonl();
    let lines: Vec<&str> = text.lines().collect();
    let with = |header: &str, frame: &str| format!("{header}\n{frame}\n");
    // A frame whose second tool has a reading too few.
    let mut f: serde_json::Value = serde_json::from_str(lines[1]).unwrap();
    f["tools"][1]["joints"].as_array_mut().unwrap().pop();
    let e = MultiSequence::parse(&with(lines[0], &f.to_string())).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (2, "tools[1].joints"), "{e}");
    // A frame with one tool for a header with two.
    let mut f: serde_json::Value = serde_json::from_str(lines[1]).unwrap();
    f["tools"].as_array_mut().unwrap().pop();
    let e = MultiSequence::parse(&with(lines[0], &f.to_string())).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (2, "tools"), "{e}");
    // A tool without its calibration.
    let mut h: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    h["tools"][0].as_object_mut().unwrap().remove("camera_from_base");
    let e = MultiSequence::parse(&with(&h.to_string(), lines[1])).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (1, "tools[0].camera_from_base"), "{e}");
    // No tools.
    let mut h: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    h["tools"] = serde_json::json!([]);
    assert_eq!(MultiSequence::parse(&with(&h.to_string(), lines[1])).unwrap_err().field, "tools");
    // A version 2 file is not a version 1 one: the version 1 reader says so.
    assert!(Sequence::parse(&text).is_err());
}

#[test]
fn the_two_psm_scene_crosses_leaves_the_image_and_keeps_its_truth() {
    for eye_in_hand in [false, true] {
        let seq = two_psm::simulate(&Params::paper(), eye_in_hand, 3, 140);
        let back = MultiSequence::parse(&seq.to_jsonl()).unwrap();
        assert_eq!(back, seq, "a version 2 sequence reads back as written");
        let cam = &seq.header.cameras[0];
        let pixel = |f: &MultiFrame, k: usize| {
            let m = f.tools[k].truth.as_ref().unwrap().camera_from_end_effector.unwrap();
            [cam.fx * m[0][3] / m[2][3] + cam.cx, cam.fy * m[1][3] / m[2][3] + cam.cy]
        };
        let closest = seq.frames.iter().map(|f| {
            let (a, b) = (pixel(f, 0), pixel(f, 1));
            (a[0] - b[0]).hypot(a[1] - b[1])
        });
        assert!(closest.fold(f64::INFINITY, f64::min) < 40.0, "the end effectors' images come within 40 px");
        assert!(seq.frames.iter().any(|f| pixel(f, 1)[0] > cam.width), "the second tool's end effector leaves the image");
        // Each tool's recorded Lumped Error puts its end effector where its
        // truth says (eq:final_estimation_equation, the readings beyond n_b
        // corrected to the truth), as for one tool.
        for k in 0..2 {
            let view = tool_sequence(&seq, k).unwrap();
            let scene = view.scene::<f64>().unwrap();
            for (i, f) in view.frames.iter().enumerate() {
                let t = f.truth.as_ref().unwrap();
                let q = t.joints.as_ref().unwrap();
                let mut corrected = f.joints.clone();
                corrected[scene.n_b..].copy_from_slice(&q[scene.n_b..]);
                let calibrated = scene.mount.camera_from_base(&f.camera_joints);
                let ee = camera_from_end_effector(&calibrated, &pose_from_vector(&t.lumped.unwrap()), &scene.robot, scene.n_b, &corrected);
                let (dt, dr) = pose_error(&rows(t.camera_from_end_effector.as_ref().unwrap()), &ee);
                assert!(dt < 1e-9 && dr < 1e-9, "tool {k} frame {i}: {dt} m, {dr} rad");
            }
        }
    }
}

#[test]
fn each_of_two_tools_is_tracked_as_well_as_alone() {
    // Two PSMs, every detection unlabelled: each tool's filter, fed what
    // the router gives it, against calibration only and against the same
    // tool tracked alone (every detection, the other tool's as false
    // ones), over frames 100-139 of three scenes per camera case.
    for eye_in_hand in [false, true] {
        for scene in 1..=3 {
            let seq = two_psm::simulate(&Params::paper(), eye_in_hand, scene, 140);
            let opts = Options { mode: Mode::LumpedJoints, seed: 1, ..Options::default() };
            let routed = tool_errors(&seq, &replay_multi(&seq, opts, Together::ROUTED).unwrap(), 100..140);
            let alone = tool_errors(&seq, &replay_multi(&seq, opts, Together::ALONE).unwrap(), 100..140);
            for k in 0..2 {
                let view = tool_sequence(&seq, k).unwrap();
                let (cal, _) = lumped_tests::converged_error(&view, &calibration_only(&view), 100..140);
                let ((p, o), (pa, oa)) = (routed[k].unwrap(), alone[k].unwrap());
                let case = format!("eye_in_hand {eye_in_hand} scene {scene} tool {k}: routed {:.2} mm {:.2} deg, alone {:.2} mm {:.2} deg, calibration {:.1} mm", p * 1e3, o.to_degrees(), pa * 1e3, oa.to_degrees(), cal * 1e3);
                let (p_max, o_max) = if eye_in_hand { (1.0e-3, 1.5f64.to_radians()) } else { (0.5e-3, 1.2f64.to_radians()) };
                assert!(p < p_max && o < o_max && p < 0.1 * cal, "{case}");
                assert!(p < 1.5 * pa + 0.1e-3 && o < 1.5 * oa + 0.2f64.to_radians(), "{case}");
            }
        }
    }
}

#[test]
fn two_tools_track_the_camera_shake_better_than_one() {
    // Camera on the ECM: its readings' white noise (the shake) is common to
    // both tools. Against the simulator's truth (true ECM joints less the
    // readings, less the run's constant bias), the shake each tool's
    // particles carry after the frame, routed alone and routed with the
    // shake shared, over three scenes and both tools: sharing must lower
    // the mean error, and the shake must be tracked at all (1 is what a
    // zero estimate scores). Measured (results.md, seeds 0-9 medians):
    // 0.45-0.54 shared against 0.49-0.60 not.
    use lumped_tools::multi_replay::shake_errors;
    let (mut shared, mut alone) = (Vec::new(), Vec::new());
    for scene in 0..3 {
        let seq = two_psm::simulate(&Params::paper(), true, scene, 140);
        let opts = Options { mode: Mode::Lumped, seed: 2, ..Options::default() };
        shared.extend(shake_errors(&seq, &replay_multi(&seq, opts, Together::SHARED).unwrap(), 100..140).into_iter().map(Option::unwrap));
        alone.extend(shake_errors(&seq, &replay_multi(&seq, opts, Together::ROUTED).unwrap(), 100..140).into_iter().map(Option::unwrap));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let case = format!("shake error, prior deviations: shared {shared:.2?}, alone {alone:.2?}");
    assert!(mean(&alone) < 0.8 && mean(&shared) < mean(&alone), "{case}");
    // A stationary camera has no shake to share: the same bits either way.
    let seq = two_psm::simulate(&Params::paper(), false, 1, 60);
    let opts = Options { mode: Mode::Lumped, particles: Some(300), seed: 2, ..Options::default() };
    let (a, b) = (replay_multi(&seq, opts, Together::SHARED).unwrap(), replay_multi(&seq, opts, Together::ROUTED).unwrap());
    assert!(a.lines.iter().zip(&b.lines).all(|(x, y)| x.tools.iter().zip(&y.tools).all(|(p, q)| p.lumped == q.lumped)));
}

#[test]
fn weighing_by_the_shake_moves_the_noise_and_counts_once() {
    // One tracker on the ECM sample: its shake likelihood is its noise
    // posterior over the prior (so prior x likelihood gives the posterior
    // back, where the image saw the reading), a weighing by a tight
    // likelihood pulls the particles' noise towards it, and a second
    // weighing of the same frame, a stationary camera or a wrong count is
    // refused with the tracker unchanged.
    use lumped::{CameraNoise, HeapTracker, StepError};
    use rand_core::SeedableRng;
    let seq = sequence("psm_eye_in_hand_seed1");
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(4);
    let (scene, config) = (seq.scene::<f64>().unwrap(), seq.config::<f64>(Mode::Lumped).unwrap());
    let mut t = HeapTracker::<f64, _, 16>::on_heap(scene, config, 500, &mut rng).unwrap();
    let prior = t.noise_prior().unwrap();
    assert_eq!(prior.deviations(), &seq.config::<f64>(Mode::Lumped).unwrap().camera_joint_noise_std[..]);
    let unit = CameraNoise::centred(&[1.0; 4]);
    assert_eq!(t.weigh_by_noise(&unit, &mut rng), Err(StepError::InvalidNoiseLikelihood), "no step yet");
    for f in &seq.frames[..30] {
        f.owned::<f64>(seq.header.cameras.len()).unwrap().with(|frame| t.step(frame, &mut rng)).unwrap();
    }
    let (post, l) = (t.camera_noise().unwrap(), t.shake_likelihood().unwrap());
    let mut seen = 0;
    for j in 0..4 {
        let (pp, pl, p0) = (post.std[j].powi(-2), l.std[j].powi(-2), prior.std[j].powi(-2));
        if l.std[j].is_finite() {
            seen += 1;
            assert!((pp - (pl + p0)).abs() < 1e-9 * pp && (post.mean[j] * pp - l.mean[j] * pl).abs() < 1e-9 * pp * prior.std[j], "reading {j}: {post:?} {l:?}");
        }
    }
    assert!(seen >= 2, "the image sees at least the ECM's pan and tilt: {l:?}");
    // A likelihood one posterior deviation off the posterior's mean, as
    // tight: the weighed mean moves most of the way there.
    let mut pull = post;
    for j in 0..4 {
        pull.mean[j] += post.std[j];
    }
    let before = t.clone();
    t.weigh_by_noise(&pull, &mut rng).unwrap();
    let after = t.camera_noise().unwrap();
    for j in 0..4 {
        let moved = (after.mean[j] - post.mean[j]) / post.std[j];
        assert!(moved > 0.3 && moved < 0.8, "reading {j}: moved {moved:.2} posterior deviations (0.5 for two equal Gaussians)");
    }
    assert!(t.shake_likelihood().is_none(), "weighed: no longer this tool's frame alone");
    let again = t.clone();
    assert_eq!(t.weigh_by_noise(&pull, &mut rng), Err(StepError::InvalidNoiseLikelihood));
    assert_eq!(t, again, "a refused weighing changes nothing");
    let mut wrong = pull;
    wrong.count = 3;
    let mut fresh = before.clone();
    assert_eq!(fresh.weigh_by_noise(&wrong, &mut rng), Err(StepError::InvalidNoiseLikelihood));
    assert_eq!(fresh, before);
    let mut nan = pull;
    nan.mean[1] = f64::NAN;
    assert_eq!(fresh.weigh_by_noise(&nan, &mut rng), Err(StepError::InvalidNoiseLikelihood));
    // A stationary camera: no shake.
    let still = sequence("psm_stationary_seed1");
    let mut s = HeapTracker::<f64, _, 16>::on_heap(still.scene::<f64>().unwrap(), still.config::<f64>(Mode::Lumped).unwrap(), 100, &mut rng).unwrap();
    still.frames[0].owned::<f64>(still.header.cameras.len()).unwrap().with(|frame| s.step(frame, &mut rng)).unwrap();
    assert!(s.noise_prior().is_none() && s.camera_noise().is_none() && s.shake_likelihood().is_none());
    assert_eq!(s.weigh_by_noise(&unit, &mut rng), Err(StepError::InvalidNoiseLikelihood));
}

#[test]
fn a_tool_that_is_not_tracking_never_takes_a_detection_from_one_that_is() {
    // The router on the two-PSM scene's first frame, with tool 0 at its
    // true pose (the truth as its estimate) and tool 1 not tracking: every
    // detection within tool 0's gate of its true features goes to tool 0
    // alone, every other one to both.
    let seq = two_psm::simulate(&Params::paper(), false, 2, 1);
    let view = tool_sequence(&seq, 0).unwrap();
    let scene = view.scene::<f64>().unwrap();
    let f = &seq.frames[0];
    let t = f.tools[0].truth.as_ref().unwrap();
    let cfg = view.config::<f64>(Mode::Lumped).unwrap();
    let gate = Gate::of(&cfg);
    // The truth as a correction: the Lumped Error and, in Lumped Error mode,
    // no joint errors beyond it (the truth joints replace the readings).
    let mut rng = <rand_xoshiro::Xoshiro256PlusPlus as rand_core::SeedableRng>::seed_from_u64(0);
    let tracker = lumped::HeapTracker::<f64, lumped::DhChain<f64>, 16>::on_heap(scene.clone(), cfg, 10, &mut rng).unwrap();
    let mut correction = tracker.correction();
    correction.lumped = t.lumped.unwrap();
    correction.started = true;
    // The readings to n_b (the Lumped Error is relative to them), the true
    // joints after it: the true pose (eq:final_estimation_equation).
    let mut q = f.tools[0].joints.clone();
    q[scene.n_b..].copy_from_slice(&t.joints.as_ref().unwrap()[scene.n_b..]);
    for (c, cam) in scene.rig.cameras().iter().enumerate() {
        let expected = Expected::at(&tracker.corrector(), &correction, &scene.model, cam, &q, &[], gate);
        assert!(expected.points.len() >= 4, "tool 0 shows its markers");
        let points: Vec<[f64; 2]> = f.points[c].clone();
        let shared = [CameraObservations { points: &points, edges: &[], keypoints: &[] }];
        // Tool 0 at its truth, tool 1 not tracking.
        let routes = Routes::by_estimates(&shared, 2, |_, k| (k == 0).then(|| expected.clone()));
        let mut mine = 0;
        for (i, d) in points.iter().enumerate() {
            let near = expected.points.iter().any(|p| gate.point_gamma * ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2)) <= gate.point_max_cost);
            assert_eq!((routes.takes(0, 0, i, 0), routes.takes(0, 0, i, 1)), (true, !near), "camera {c} detection {d:?}");
            mine += usize::from(near);
        }
        assert!(mine >= 3, "camera {c}: tool 0's detections are recognised as its own ({mine})");
    }
}

#[test]
fn the_c_abi_steps_several_tools_as_the_replay_does() {
    // lumped_tools_step (called as C calls it) against the Rust replay of
    // the same version 2 sequence: trackers from each tool's header JSON
    // with the replay's tool seeds, the unlabelled detections passed as
    // such; the same Lumped Errors bit for bit on every frame. Then the
    // same with lumped_tools_share_shake after each step against the
    // replay that shares the camera's shake.
    use lumped_ffi::*;
    let seq = two_psm::simulate(&Params::paper(), true, 2, 40);
    let opts = Options { mode: Mode::LumpedJoints, particles: Some(200), seed: 3, ..Options::default() };
    let trackers = c_replay_matches(&seq, opts, Together::ROUTED);
    for t in trackers {
        assert_eq!(lumped_tracker_free(t), LumpedStatus::Ok);
    }
    let trackers = c_replay_matches(&seq, opts, Together::SHARED);
    refusals(&seq, trackers);
}

/// Replays `seq` through the C ABI (`lumped_tools_step`, and
/// `lumped_tools_share_shake` when `together` shares the shake), asserting
/// the Rust replay's Lumped Errors bit for bit; returns the trackers.
fn c_replay_matches(seq: &MultiSequence, opts: Options, together: Together) -> Vec<*mut lumped_ffi::LumpedTracker> {
    use lumped_ffi::*;
    use lumped_tools::multi_replay::tool_seed;
    let rust = replay_multi(seq, opts, together).unwrap();
    let mut trackers = Vec::new();
    for k in 0..2 {
        let json = serde_json::to_string(&seq.header.tool_header(k).unwrap()).unwrap();
        let mut t = std::ptr::null_mut();
        let s = lumped_tracker_new_from_json(json.as_ptr().cast(), json.len(), LumpedMode::LumpedJoints as i32, 200, tool_seed(opts.seed, k), &mut t);
        assert_eq!(s, LumpedStatus::Ok);
        trackers.push(t);
    }
    let flat = |l: &[[f64; 2]]| l.iter().flatten().copied().collect::<Vec<f64>>();
    for (i, f) in seq.frames.iter().enumerate() {
        let lists: Vec<(Vec<f64>, Vec<f64>)> = (0..f.points.len()).map(|c| (flat(&f.points[c]), flat(&f.edges[c]))).collect();
        let cams: Vec<LumpedCameraFrame> = lists
            .iter()
            .map(|(p, e)| LumpedCameraFrame {
                points: p.as_ptr(),
                point_count: p.len() / 2,
                edges: e.as_ptr(),
                edge_count: e.len() / 2,
                keypoints: std::ptr::null(),
                keypoint_count: 0,
            })
            .collect();
        let frames: Vec<LumpedFrame> = f
            .tools
            .iter()
            .map(|t| LumpedFrame {
                joints: t.joints.as_ptr(),
                joint_count: t.joints.len(),
                camera_joints: f.camera_joints.as_ptr(),
                camera_joint_count: f.camera_joints.len(),
                cameras: std::ptr::null(),
                camera_count: 0,
                has_time: 1,
                time: f.t,
            })
            .collect();
        let mut statuses = [-1i32; 2];
        let s = lumped_tools_step(trackers.as_ptr(), 2, frames.as_ptr(), cams.as_ptr(), cams.len(), std::ptr::null_mut(), statuses.as_mut_ptr());
        assert_eq!((s, statuses), (LumpedStatus::Ok, [0, 0]), "frame {i}");
        if together.share_noise {
            let mut weighed = [-1i32; 2];
            assert_eq!(lumped_tools_share_shake(trackers.as_ptr(), 2, weighed.as_mut_ptr()), LumpedStatus::Ok);
            // Each tool sees the other from its first frame on; once a frame.
            assert_eq!(weighed, [1, 1], "frame {i}");
            assert_eq!(lumped_tools_share_shake(trackers.as_ptr(), 2, weighed.as_mut_ptr()), LumpedStatus::Ok);
            assert_eq!(weighed, [0, 0], "frame {i}, again");
        }
        for (k, t) in trackers.iter().enumerate() {
            let mut lumped = [0.0; 6];
            assert_eq!(lumped_tracker_lumped_error(*t, lumped.as_mut_ptr()), LumpedStatus::Ok);
            assert_eq!(lumped, rust.lines[i].tools[k].lumped, "frame {i} tool {k} ({together:?})");
        }
    }
    trackers
}

/// A refused frame, a tracker named twice and no tools, on `trackers`
/// (then freed).
fn refusals(seq: &MultiSequence, trackers: Vec<*mut lumped_ffi::LumpedTracker>) {
    use lumped_ffi::*;
    // A frame one tool refuses (a reading short): the other steps, the
    // refusing one is left as it was, the call returns its status.
    let f = &seq.frames[0];
    let before: Vec<[f64; 6]> = trackers.iter().map(|t| {
        let mut l = [0.0; 6];
        lumped_tracker_lumped_error(*t, l.as_mut_ptr());
        l
    }).collect();
    let short = &f.tools[1].joints[..6];
    let frames: Vec<LumpedFrame> = [&f.tools[0].joints[..], short]
        .iter()
        .map(|q| LumpedFrame {
            joints: q.as_ptr(),
            joint_count: q.len(),
            camera_joints: f.camera_joints.as_ptr(),
            camera_joint_count: f.camera_joints.len(),
            cameras: std::ptr::null(),
            camera_count: 0,
            has_time: 1,
            time: 100.0,
        })
        .collect();
    let mut statuses = [-1i32; 2];
    let s = lumped_tools_step(trackers.as_ptr(), 2, frames.as_ptr(), std::ptr::null(), 0, std::ptr::null_mut(), statuses.as_mut_ptr());
    assert!(s != LumpedStatus::Ok && statuses[0] == 0 && statuses[1] == s as i32, "{s:?} {statuses:?}");
    let after: Vec<[f64; 6]> = trackers.iter().map(|t| {
        let mut l = [0.0; 6];
        lumped_tracker_lumped_error(*t, l.as_mut_ptr());
        l
    }).collect();
    assert!(after[0] != before[0] && after[1] == before[1], "tool 0 stepped, tool 1 unchanged");
    // The same tracker twice, or no tools: refused, nothing stepped.
    let twice = [trackers[0], trackers[0]];
    let f0 = LumpedFrame { joints: std::ptr::null(), joint_count: 0, camera_joints: std::ptr::null(), camera_joint_count: 0, cameras: std::ptr::null(), camera_count: 0, has_time: 0, time: 0.0 };
    let frames = [f0, f0];
    let s = lumped_tools_step(twice.as_ptr(), 2, frames.as_ptr(), std::ptr::null(), 0, std::ptr::null_mut(), std::ptr::null_mut());
    assert_eq!(s, LumpedStatus::InvalidArgument);
    assert_eq!(lumped_tools_step(trackers.as_ptr(), 0, frames.as_ptr(), std::ptr::null(), 0, std::ptr::null_mut(), std::ptr::null_mut()), LumpedStatus::InvalidLength);
    assert_eq!(lumped_tools_share_shake(twice.as_ptr(), 2, std::ptr::null_mut()), LumpedStatus::InvalidArgument);
    assert_eq!(lumped_tools_share_shake(trackers.as_ptr(), 0, std::ptr::null_mut()), LumpedStatus::InvalidLength);
    assert_eq!(lumped_tools_share_shake(std::ptr::null(), 2, std::ptr::null_mut()), LumpedStatus::NullPointer);
    // Tool 0's last step saw nothing (no detections) and tool 1 refused its
    // frame after being weighed by tool 0's last one: neither gives a
    // likelihood nor is weighed.
    let mut weighed = [-1i32; 2];
    assert_eq!(lumped_tools_share_shake(trackers.as_ptr(), 2, weighed.as_mut_ptr()), LumpedStatus::Ok);
    assert_eq!(weighed, [0, 0]);
    for t in trackers {
        assert_eq!(lumped_tracker_free(t), LumpedStatus::Ok);
    }
}

/// Tool `k`'s fixed-capacity tracker as the replay sets it up: its view's
/// scene and settings, `N` particles, the replay's tool seed.
type FixedTool = lumped::multi::Tool<lumped::Tracker<f64, lumped::DhChain<f64>, 200, { lumped_tools::replay::HOST_STATE }>, rand_xoshiro::Xoshiro256PlusPlus>;

fn fixed_tool(seq: &MultiSequence, k: usize, mode: Mode, seed: u64) -> FixedTool {
    use rand_core::SeedableRng;
    let view = tool_sequence(seq, k).unwrap();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(lumped_tools::multi_replay::tool_seed(seed, k));
    let tracker = lumped::Tracker::new(view.scene::<f64>().unwrap(), view.config::<f64>(mode).unwrap(), &mut rng).unwrap();
    lumped::multi::Tool { tracker, rng }
}

/// One frame by the rule of `lumped::multi`'s text, from its parts:
/// routes by every tool's estimate at its readings, each tool stepped on
/// its own detections and those routed to it, then (`share`) each tool's
/// shake likelihood read, and each weighed by the others'. Returns the
/// tools weighed.
fn oracle_frame(tools: &mut [FixedTool], frames: &[lumped::Frame<f64>], unlabelled: &[lumped::CameraObservations<f64>], share: bool) -> u32 {
    use lumped::multi::{shake_of_others, tool_frame, Routes};
    let routes = Routes::by_estimates(unlabelled, tools.len(), |c, k| tools[k].tracker.expected(c, frames[k].joints, frames[k].camera_joints));
    for (k, t) in tools.iter_mut().enumerate() {
        let mine = tool_frame(&frames[k], unlabelled, &routes, k).unwrap();
        mine.with(|f| t.tracker.step(f, &mut t.rng)).unwrap();
    }
    if !share {
        return 0;
    }
    let seen: Vec<_> = tools.iter().map(|t| t.tracker.shake_likelihood()).collect();
    let mut weighed = 0;
    for (k, t) in tools.iter_mut().enumerate() {
        if shake_of_others(&seen, k).is_some_and(|l| t.tracker.weigh_by_noise(&l, &mut t.rng).is_ok()) {
            weighed |= 1 << k;
        }
    }
    weighed
}

#[test]
fn a_fixed_capacity_tools_value_tracks_two_psms_as_the_replay_does() {
    // lumped::multi::Tools, three tools' room inside the value (no heap),
    // fed core frames built here from the file (each tool's readings and
    // labelled lists, the unlabelled ones per camera), against the replay
    // (heap trackers, its own frame conversion) and against the module's
    // rule spelled out here from its parts (`oracle_frame`: routes by the
    // estimates, each tool's merged frame, the shake's likelihoods read
    // from all before any weighing): the same Lumped Errors bit for bit,
    // routed and with the shake shared; and each tool's pose against the
    // simulator's truth, well inside the calibration's error.
    use lumped::multi::{Together, Tools};
    use lumped::{CameraObservations, Frame};
    let seq = two_psm::simulate(&Params::paper(), true, 2, 60);
    let opts = Options { mode: Mode::LumpedJoints, particles: Some(200), seed: 4, ..Options::default() };
    for together in [Together::ROUTED, Together::SHARED] {
        let rust = replay_multi(&seq, opts, together).unwrap();
        let mut tools: Box<Tools<_, _, 3>> = Box::new(Tools::new(together));
        let mut oracle: Vec<FixedTool> = Vec::new();
        for k in 0..2 {
            assert_eq!(tools.add(fixed_tool(&seq, k, opts.mode, opts.seed)).ok(), Some(k));
            oracle.push(fixed_tool(&seq, k, opts.mode, opts.seed));
        }
        let mut errors = vec![Vec::new(); 2];
        for (i, f) in seq.frames.iter().enumerate() {
            fn list(l: &[Vec<[f64; 2]>], c: usize) -> &[[f64; 2]] {
                l.get(c).map_or(&[], |l| l)
            }
            let own: Vec<Vec<CameraObservations<f64>>> =
                f.tools.iter().map(|t| (0..2).map(|c| CameraObservations { points: list(&t.points, c), edges: list(&t.edges, c), keypoints: &[] }).collect()).collect();
            let frames: Vec<Frame<f64>> =
                f.tools.iter().zip(&own).map(|(t, cams)| Frame { joints: &t.joints, camera_joints: &f.camera_joints, cameras: cams, time: Some(f.t) }).collect();
            let unlabelled: Vec<_> = f.points.iter().zip(&f.edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
            let done = tools.step(&frames, &unlabelled, |k, r| assert!(r.is_ok(), "frame {i} tool {k}")).unwrap();
            let weighed = oracle_frame(&mut oracle, &frames, &unlabelled, together.share_noise);
            assert_eq!((done.stepped, done.weighed), (0b11, weighed), "frame {i}");
            assert!(weighed == 0 || together.share_noise);
            for (k, (t, o)) in tools.tools().iter().zip(&oracle).enumerate() {
                assert_eq!(t.tracker.estimate().lumped, rust.lines[i].tools[k].lumped, "frame {i} tool {k} ({together:?})");
                assert_eq!(t.tracker.estimate().lumped, o.tracker.estimate().lumped, "frame {i} tool {k} ({together:?}), oracle");
                if i >= 40 {
                    let truth = f.tools[k].truth.as_ref().unwrap().camera_from_end_effector.unwrap();
                    errors[k].push(pose_error(&rows(&truth), &t.tracker.camera_from_end_effector().unwrap()).0);
                }
            }
        }
        for (k, e) in errors.into_iter().enumerate() {
            let view = tool_sequence(&seq, k).unwrap();
            let (cal, _) = lumped_tests::converged_error(&view, &calibration_only(&view), 40..60);
            let median = lumped_tests::median(e);
            assert!(median < 0.2 * cal && median < 2e-3, "tool {k}: {:.2} mm, calibration {:.1} mm", median * 1e3, cal * 1e3);
        }
    }
}

#[test]
fn a_full_tools_value_gives_the_tool_back_and_a_wrong_frame_steps_nothing() {
    use lumped::multi::{Together, Tools, ToolsError};
    let seq = two_psm::simulate(&Params::paper(), false, 1, 2);
    let mut tools: Box<Tools<_, _, 3>> = Box::new(Tools::new(Together::ROUTED));
    for k in [0, 1, 0] {
        assert!(tools.add(fixed_tool(&seq, k, Mode::Lumped, 1)).is_ok());
    }
    let back = tools.add(fixed_tool(&seq, 1, Mode::Lumped, 1)).unwrap_err();
    assert!(back == fixed_tool(&seq, 1, Mode::Lumped, 1), "the fourth tool comes back whole");
    let f = &seq.frames[0];
    let frame = |k: usize| lumped::Frame { joints: &f.tools[k].joints, camera_joints: &[], cameras: &[], time: None };
    // Two frames for three tools: refused, nothing stepped.
    let two = [frame(0), frame(1)];
    assert_eq!(tools.step(&two, &[], |_, _| panic!("no tool steps")), Err(ToolsError::Count { tools: 3, frames: 2 }));
    // A third tool whose rig has one camera less: refused, nothing stepped.
    let mut scene = tools.tools()[2].tracker.scene().clone();
    let mut rig = lumped::Rig::new();
    rig.add(scene.rig.cameras()[0]).unwrap();
    scene.rig = rig;
    let config = tools.tools()[2].tracker.config().clone();
    let t = &mut tools.tools_mut()[2];
    t.tracker = lumped::Tracker::new(scene, config, &mut t.rng).unwrap();
    let three = [frame(0), frame(1), frame(0)];
    assert_eq!(tools.step(&three, &[], |_, _| panic!("no tool steps")), Err(ToolsError::Cameras { tool: 2, cameras: 1, first: 2 }));
    // On the heap any number: a fourth tool (the scene's two tools twice)
    // is taken, and every tool steps.
    let mut heap: lumped::multi::HeapTools<_, _> = lumped::multi::HeapTools::new(Together::ROUTED);
    for k in [0, 1, 0, 1] {
        assert!(heap.add(fixed_tool(&seq, k, Mode::Lumped, 1)).is_ok());
    }
    let four = [frame(0), frame(1), frame(0), frame(1)];
    let mut stepped = 0;
    let done = heap.step(&four, &[], |_, r| stepped += usize::from(r.is_ok())).unwrap();
    assert_eq!((done.stepped, done.weighed, stepped), (0b1111, 0, 4));
}

#[test]
fn tools_of_trackers_built_in_place_step_as_tools_that_own_them() {
    // The firmware's way: each tracker built where it lives
    // (`Tracker::init_in`, here in boxed slots standing for `static`s),
    // the `Tools` borrowing them. Against a `Tools` owning trackers set up
    // by value from the same scenes and seeds: the same Lumped Errors bit
    // for bit, frame by frame (the ECM camera, the shake shared).
    use lumped::multi::{Tool, Together, Tools};
    use lumped::{CameraObservations, Frame};
    use rand_core::SeedableRng;
    use std::mem::MaybeUninit;
    type Fixed = lumped::Tracker<f64, lumped::DhChain<f64>, 200, { lumped_tools::replay::HOST_STATE }>;
    let seq = two_psm::simulate(&Params::paper(), true, 2, 30);
    let mut slots: Vec<Box<MaybeUninit<Fixed>>> = (0..2).map(|_| Box::new(MaybeUninit::uninit())).collect();
    let mut borrowed: Box<Tools<&mut Fixed, rand_xoshiro::Xoshiro256PlusPlus, 3>> = Box::new(Tools::new(Together::SHARED));
    for (k, slot) in slots.iter_mut().enumerate() {
        let view = tool_sequence(&seq, k).unwrap();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(lumped_tools::multi_replay::tool_seed(6, k));
        let tracker = Fixed::init_in(slot, view.scene().unwrap(), view.config(Mode::LumpedJoints).unwrap(), 200, &mut rng).unwrap();
        assert!(borrowed.add(Tool { tracker, rng }).is_ok());
    }
    let mut owned: Box<Tools<Fixed, _, 3>> = Box::new(Tools::new(Together::SHARED));
    for k in 0..2 {
        assert!(owned.add(fixed_tool(&seq, k, Mode::LumpedJoints, 6)).is_ok());
    }
    let mut both = 0;
    for (i, f) in seq.frames.iter().enumerate() {
        let frames: Vec<Frame<f64>> = f.tools.iter().map(|t| Frame { joints: &t.joints, camera_joints: &f.camera_joints, cameras: &[], time: Some(f.t) }).collect();
        let unlabelled: Vec<_> = f.points.iter().zip(&f.edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
        let a = borrowed.step(&frames, &unlabelled, |_, r| assert!(r.is_ok())).unwrap();
        let b = owned.step(&frames, &unlabelled, |_, r| assert!(r.is_ok())).unwrap();
        assert_eq!(a, b, "frame {i}: the same tools weighed by the other's shake");
        both += usize::from(a.weighed == 0b11);
        for (x, y) in borrowed.tools().iter().zip(owned.tools()) {
            assert_eq!(x.tracker.estimate().lumped, y.tracker.estimate().lumped, "frame {i}");
        }
    }
    // (A tool reported lost gives no likelihood, and is still weighed.)
    assert!(both >= 20, "the shake shared on {both} of 30 frames");
}

#[test]
fn a_tool_that_refuses_its_frame_is_left_out_of_the_shared_shake() {
    // Camera on the ECM, the shake shared. Frame 0: every detection is
    // tool 1's own and tool 0 sees nothing, so tool 1's likelihood finds
    // no other tool and tool 1 is not weighed (it keeps its frame-0
    // likelihood). Frame 1: tool 1's readings are short (refused, left as
    // it was) and tool 0 gets every detection. Tool 1's frame-0 shake is
    // not this frame's: tool 0 must not be weighed by it, and tool 1 not
    // by tool 0's.
    use lumped::multi::{Together, Tools};
    use lumped::{CameraObservations, Frame, StepError};
    let seq = two_psm::simulate(&Params::paper(), true, 2, 2);
    let mut tools: Box<Tools<_, _, 3>> = Box::new(Tools::new(Together::SHARED));
    for k in 0..2 {
        assert!(tools.add(fixed_tool(&seq, k, Mode::Lumped, 3)).is_ok());
    }
    let (f0, f1) = (&seq.frames[0], &seq.frames[1]);
    let all: Vec<_> = f0.points.iter().zip(&f0.edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
    let frame0 = [
        Frame { joints: &f0.tools[0].joints, camera_joints: &f0.camera_joints, cameras: &[], time: Some(f0.t) },
        Frame { joints: &f0.tools[1].joints, camera_joints: &f0.camera_joints, cameras: &all, time: Some(f0.t) },
    ];
    let done = tools.step(&frame0, &[], |k, r| assert!(r.is_ok(), "frame 0 tool {k}")).unwrap();
    assert_eq!((done.stepped, done.weighed), (0b11, 0), "tool 0 saw nothing: nobody weighed");
    assert!(tools.tools()[1].tracker.shake_likelihood().is_some(), "tool 1 keeps its frame-0 likelihood");
    let before = tools.tools()[1].clone();
    let unlabelled: Vec<_> = f1.points.iter().zip(&f1.edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
    let frame1 = [
        Frame { joints: &f1.tools[0].joints, camera_joints: &f1.camera_joints, cameras: &[], time: Some(f1.t) },
        Frame { joints: &f1.tools[1].joints[..6], camera_joints: &f1.camera_joints, cameras: &[], time: Some(f1.t) },
    ];
    let mut refused = Vec::new();
    let done = tools.step(&frame1, &unlabelled, |k, r| {
        if let Err(e) = r {
            refused.push((k, e));
        }
    });
    assert_eq!(refused, [(1, StepError::WrongReadingCount)]);
    assert_eq!(done.map(|d| (d.stepped, d.weighed)), Ok((0b01, 0)), "tool 0 stepped and not weighed by tool 1's old shake");
    assert!(tools.tools()[1] == before, "the refusing tool is left as it was");
    assert!(tools.tools()[0].tracker.shake_likelihood().is_some(), "tool 0's own frame, not weighed");
}

//! Checked conversions from the C structs into the core's types.

use crate::types::*;
use crate::{input, slice, Scalar};
use heapless::Vec;
use lumped::camera::{Camera, Intrinsics, Rig, MAX_CAMERAS};
use lumped::features::{Cylinder, Keypoint, PointFeature, ToolModel};
use lumped::filter::{KeypointDetection, OwnedFrame, PerReading, SetupError, StepError, MAX_DETECTIONS};
use lumped::lumped::{CameraArm, Mount};
use lumped::nalgebra::Vector3;
use lumped::se3::{pose_from_rows, rows_from_pose};
use lumped::{bounded, Config, DhChain, DhJoint, FeatureCombination, JointKind, KeypointCombination, Link, Mode, Pose, Real, Scene};

/// `$r`, and if it failed, the thread's message (`lumped_last_error`) names
/// the field before what was wrong: `field!(finite(&v), "setup.robot.rows[{i}]")`
/// gives "setup.robot.rows[2]: a reading or value is NaN or infinite"
/// (nothing at all in `no_std` builds, which keep no message).
macro_rules! field {
    ($r:expr, $($name:tt)+) => {
        $r.map_err(|s: LumpedStatus| {
            crate::last_error::within(&format_args!($($name)+), s);
            s
        })
    };
}

/// The core's value of a C code (`LumpedMode`, a combination's number): the
/// codes are the core's own (`Mode::code`, ...).
fn code<T>(c: impl TryInto<u8>, from_code: fn(u8) -> Option<T>) -> Result<T, LumpedStatus> {
    c.try_into().ok().and_then(from_code).ok_or(LumpedStatus::InvalidArgument)
}

pub(crate) fn mode(m: i32) -> Result<Mode, LumpedStatus> {
    code(m, Mode::from_code)
}

/// A link code (`Link::code`: frame k, `LUMPED_LINK_JAW_*`), frames up to
/// `LUMPED_MAX_JOINTS`.
pub(crate) fn link(l: i32) -> Result<Link, LumpedStatus> {
    match Link::from_code(l) {
        Some(Link::Frame(k)) if usize::from(k) > LUMPED_MAX_JOINTS => Err(LumpedStatus::InvalidArgument),
        Some(link) => Ok(link),
        None => Err(LumpedStatus::InvalidArgument),
    }
}

fn finite(v: &[f64]) -> Result<(), LumpedStatus> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(LumpedStatus::NotFinite)
    }
}

/// A rigid transform from a row-major `double[16]`.
fn pose16(p: *const f64) -> Result<Pose<Scalar>, LumpedStatus> {
    let m = input(p.cast::<[f64; 16]>())?;
    finite(m)?;
    let rows = [0, 1, 2, 3].map(|r| [0, 1, 2, 3].map(|c| Scalar::of(m[4 * r + c])));
    pose_from_rows(&rows).map_err(|_| LumpedStatus::NotRigid)
}

/// Row-major `double[16]` of a pose.
pub(crate) fn rows16(p: &Pose<Scalar>) -> [f64; 16] {
    let r = rows_from_pose(p);
    let mut o = [0.0; 16];
    for (i, x) in o.iter_mut().enumerate() {
        *x = r[i / 4][i % 4].to_f64();
    }
    o
}

/// `at` names the robot in messages (`setup.robot`, `setup.camera_arm`).
pub(crate) fn chain(r: &LumpedRobot, at: &str) -> Result<DhChain<Scalar>, LumpedStatus> {
    let rows = field!(slice(r.rows, r.row_count), "{at}.rows")?;
    if rows.len() > LUMPED_MAX_JOINTS {
        return field!(Err(LumpedStatus::InvalidLength), "{at}.row_count: {} (at most {LUMPED_MAX_JOINTS})", rows.len());
    }
    let mut dh: Vec<DhJoint<Scalar>, LUMPED_MAX_JOINTS> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        field!(finite(&[row.alpha, row.a, row.theta, row.d, row.offset]), "{at}.rows[{i}]")?;
        let kind = match row.kind {
            x if x == LumpedJointKind::Revolute as i32 => JointKind::Revolute,
            x if x == LumpedJointKind::Prismatic as i32 => JointKind::Prismatic,
            k => return field!(Err(LumpedStatus::InvalidArgument), "{at}.rows[{i}].kind: {k} is not a LumpedJointKind"),
        };
        let r = Scalar::of;
        let j = DhJoint { kind, alpha: r(row.alpha), a: r(row.a), theta: r(row.theta), d: r(row.d), offset: r(row.offset) };
        dh.push(j).map_err(|_| LumpedStatus::InvalidLength)?;
    }
    let mut c = field!(DhChain::new(&dh).map_err(|_| LumpedStatus::InvalidArgument), "{at}.rows")?;
    match r.symmetric_jaw {
        0 => {}
        1 => c = c.with_symmetric_jaw(),
        j => return field!(Err(LumpedStatus::InvalidArgument), "{at}.symmetric_jaw: {j} (0 or 1)"),
    }
    if !r.end_effector.is_null() {
        c = c.with_end_effector(field!(pose16(r.end_effector), "{at}.end_effector")?);
    }
    Ok(c)
}

pub(crate) fn model(r: &LumpedRobot) -> Result<ToolModel<Scalar>, LumpedStatus> {
    let mut m = ToolModel::new();
    let v3 = |p: &[f64; 3]| -> Result<Vector3<Scalar>, LumpedStatus> {
        finite(p)?;
        Ok(Vector3::new(Scalar::of(p[0]), Scalar::of(p[1]), Scalar::of(p[2])))
    };
    let full = |_| LumpedStatus::InvalidLength;
    let feature = |e| match e {
        lumped::features::FeatureError::Full => LumpedStatus::InvalidLength,
        _ => LumpedStatus::InvalidArgument,
    };
    for (i, p) in field!(slice(r.points, r.point_count), "setup.robot.points")?.iter().enumerate() {
        let point = (|| Ok(PointFeature { link: link(p.link)?, position: v3(&p.position)? }))();
        field!(point.and_then(|f| m.add_point(f).map_err(full)), "setup.robot.points[{i}]")?;
    }
    for (i, c) in field!(slice(r.cylinders, r.cylinder_count), "setup.robot.cylinders")?.iter().enumerate() {
        let cylinder = (|| {
            finite(&[c.radius])?;
            Ok(Cylinder { link: link(c.link)?, point: v3(&c.point)?, direction: v3(&c.direction)?, radius: Scalar::of(c.radius) })
        })();
        field!(cylinder.and_then(|f| m.add_cylinder(f).map_err(feature)), "setup.robot.cylinders[{i}]")?;
    }
    for (i, k) in field!(slice(r.keypoints, r.keypoint_count), "setup.robot.keypoints")?.iter().enumerate() {
        let keypoint = (|| Ok(Keypoint { id: k.id, link: link(k.link)?, position: v3(&k.position)? }))();
        field!(keypoint.and_then(|f| m.add_keypoint(f).map_err(feature)), "setup.robot.keypoints[{i}]")?;
    }
    Ok(m)
}

/// The cameras and mount of a setup, with an empty robot to fill in.
pub(crate) fn scene_without_robot(s: &LumpedSetup) -> Result<Scene<Scalar, DhChain<Scalar>>, LumpedStatus> {
    let cams = field!(slice(s.cameras, s.camera_count), "setup.cameras")?;
    if cams.is_empty() || cams.len() > MAX_CAMERAS {
        return field!(Err(LumpedStatus::InvalidLength), "setup.camera_count: {} (1 to {MAX_CAMERAS})", cams.len());
    }
    let mut rig = Rig::new();
    for (i, c) in cams.iter().enumerate() {
        let camera = (|| {
            finite(&[c.width, c.height, c.fx, c.fy, c.cx, c.cy])?;
            let r = Scalar::of;
            let intrinsics = Intrinsics { width: r(c.width), height: r(c.height), fx: r(c.fx), fy: r(c.fy), cx: r(c.cx), cy: r(c.cy) };
            Ok(Camera { intrinsics, camera_from_rig: pose16(c.camera_from_rig.as_ptr())? })
        })();
        // The intrinsics' bounds (a lens's focal lengths, an image's size).
        field!(camera.and_then(|c| rig.add(c).map_err(|_| LumpedStatus::InvalidArgument)), "setup.cameras[{i}]")?;
    }
    let mount = match (s.camera_from_base.is_null(), s.camera_arm.is_null()) {
        (false, true) => Mount::Stationary { camera_from_base: field!(pose16(s.camera_from_base), "setup.camera_from_base")? },
        (true, false) => Mount::OnArm(CameraArm {
            arm: chain(input(s.camera_arm)?, "setup.camera_arm")?,
            camera_from_last_link: field!(pose16(s.camera_from_last_link), "setup.camera_from_last_link")?,
            camera_base_from_base: field!(pose16(s.camera_base_from_base), "setup.camera_base_from_base")?,
        }),
        // Both or neither: say which is missing.
        (true, true) => return field!(Err(LumpedStatus::NullPointer), "setup.camera_from_base or setup.camera_arm"),
        (false, false) => return field!(Err(LumpedStatus::InvalidArgument), "setup.camera_from_base and setup.camera_arm: give one"),
    };
    let robot = DhChain::new(&[]).map_err(|_| LumpedStatus::InvalidArgument)?;
    Ok(Scene { robot, model: ToolModel::new(), rig, mount, n_b: s.n_b })
}

pub(crate) fn config_from_c(c: &LumpedConfig) -> Result<(Config<Scalar>, usize, u64), LumpedStatus> {
    let list = |v: &[f64; LUMPED_MAX_READINGS], n: u32, name: &str| -> Result<PerReading<Scalar>, LumpedStatus> {
        let n = n as usize;
        if n > LUMPED_MAX_READINGS {
            return field!(Err(LumpedStatus::InvalidLength), "config.{name}: {n} entries (at most {LUMPED_MAX_READINGS})");
        }
        let v = v.get(..n).ok_or(LumpedStatus::InvalidLength)?;
        field!(finite(v), "config.{name}")?;
        Ok(bounded::collect(v.iter().map(|x| Scalar::of(*x))))
    };
    let scalars = [
        (c.resample_threshold, "resample_threshold"),
        (c.point_gamma, "point_gamma"),
        (c.point_max_cost, "point_max_cost"),
        (c.edge_gamma_rho, "edge_gamma_rho"),
        (c.edge_gamma_phi, "edge_gamma_phi"),
        (c.edge_max_cost, "edge_max_cost"),
        (c.keypoint_gamma, "keypoint_gamma"),
        (c.keypoint_max_cost, "keypoint_max_cost"),
        (c.stage_jitter, "stage_jitter"),
        (c.keypoint_std, "keypoint_std"),
        (c.joint_motion_walk, "joint_motion_walk"),
        (c.joint_error_spread, "joint_error_spread"),
        (c.lumped_motion_walk, "lumped_motion_walk"),
    ];
    for (x, name) in scalars {
        field!(finite(&[x]), "config.{name}")?;
    }
    field!(finite(&c.lumped_init_std), "config.lumped_init_std")?;
    field!(finite(&c.lumped_walk_std), "config.lumped_walk_std")?;
    let mut noise = list(&c.camera_joint_noise_std, c.camera_joint_count, "camera_joint_noise_std")?;
    if noise.iter().all(|x| *x == Scalar::of(0.0)) {
        noise.clear();
    }
    let r = Scalar::of;
    let config = Config {
        mode: field!(mode(c.mode), "config.mode: {} is not a LumpedMode", c.mode)?,
        resample_threshold: r(c.resample_threshold),
        lumped_init_std: c.lumped_init_std.map(r),
        lumped_walk_std: c.lumped_walk_std.map(r),
        joint_init_halfwidth: list(&c.joint_init_halfwidth, c.joint_count, "joint_init_halfwidth")?,
        joint_walk_std: list(&c.joint_walk_std, c.joint_count, "joint_walk_std")?,
        camera_joint_init_halfwidth: list(&c.camera_joint_init_halfwidth, c.camera_joint_count, "camera_joint_init_halfwidth")?,
        camera_joint_walk_std: list(&c.camera_joint_walk_std, c.camera_joint_count, "camera_joint_walk_std")?,
        camera_joint_noise_std: noise,
        joint_motion_walk: r(c.joint_motion_walk),
        joint_error_spread: r(c.joint_error_spread),
        lumped_motion_walk: r(c.lumped_motion_walk),
        point_gamma: r(c.point_gamma),
        point_max_cost: r(c.point_max_cost),
        edge_gamma_rho: r(c.edge_gamma_rho),
        edge_gamma_phi: r(c.edge_gamma_phi),
        edge_max_cost: r(c.edge_max_cost),
        keypoint_gamma: r(c.keypoint_gamma),
        keypoint_max_cost: r(c.keypoint_max_cost),
        lost_after: field!(u16::try_from(c.lost_after).map_err(|_| LumpedStatus::InvalidArgument), "config.lost_after: {} (at most 65535)", c.lost_after)?,
        max_stages: c.max_stages as usize,
        stage_jitter: r(c.stage_jitter),
        init_tries: c.init_tries as usize,
        step_tries: c.step_tries as usize,
        noise_search: c.noise_search as usize,
        guided_walk: field!(match c.guided_walk { 0 => Ok(false), 1 => Ok(true), _ => Err(LumpedStatus::InvalidArgument) }, "config.guided_walk: {} (0 or 1)", c.guided_walk)?,
        keypoint_combination: field!(code(c.keypoint_combination, KeypointCombination::from_code), "config.keypoint_combination")?,
        feature_combination: field!(code(c.feature_combination, FeatureCombination::from_code), "config.feature_combination")?,
        keypoint_std: r(c.keypoint_std),
        threads: c.threads as usize,
        // Infinite is allowed (the check off); NaN is refused by validation.
        reading_jump: c.reading_jump.map(r),
        frame_period: r(c.frame_period),
    };
    // The upper bound is the storage's: `LUMPED_MAX_PARTICLES` in caller
    // memory (the core's capacity check), `LUMPED_MAX_HEAP_PARTICLES` on
    // the heap (checked where heap trackers are made).
    let particles = c.particles as usize;
    if particles == 0 {
        return field!(Err(LumpedStatus::InvalidArgument), "config.particles: 0");
    }
    Ok((config, particles, c.seed))
}

pub(crate) fn setup_status(e: SetupError) -> LumpedStatus {
    crate::last_error::record(&e);
    match e {
        SetupError::Config(_) | SetupError::ParticleCount => LumpedStatus::InvalidArgument,
        SetupError::StateCapacity | SetupError::TooManyReadings => LumpedStatus::InvalidLength,
        _ => LumpedStatus::Setup,
    }
}

pub(crate) fn step_status(e: StepError) -> LumpedStatus {
    crate::last_error::record(&e);
    match e {
        StepError::WrongReadingCount | StepError::WrongCameraReadingCount | StepError::TooManyCameras => {
            LumpedStatus::InvalidLength
        }
        StepError::NotFinite => LumpedStatus::NotFinite,
        StepError::TooManyDetections => LumpedStatus::TooManyDetections,
        StepError::InvalidConfidence => LumpedStatus::InvalidConfidence,
        StepError::OutsideLimits => LumpedStatus::OutsideLimits,
        StepError::TimeNotIncreasing => LumpedStatus::TimeNotIncreasing,
        // Made inside the library (`lumped_tools_step`), never from C input.
        StepError::InvalidNoiseLikelihood => LumpedStatus::InvalidArgument,
    }
}

impl From<StepError> for LumpedStatus {
    /// A refused frame's status, its reason kept for `lumped_last_error`.
    fn from(e: StepError) -> Self {
        step_status(e)
    }
}

/// Checks a C frame and copies it out of C memory (every count is checked
/// before its array is read).
pub(crate) fn frame_from_c(f: &LumpedFrame) -> Result<OwnedFrame<Scalar>, LumpedStatus> {
    let j = field!(slice(f.joints, f.joint_count), "frame.joints")?;
    let cj = field!(slice(f.camera_joints, f.camera_joint_count), "frame.camera_joints")?;
    if j.len() > LUMPED_MAX_READINGS || cj.len() > LUMPED_MAX_READINGS {
        return field!(Err(LumpedStatus::InvalidLength), "frame.joint_count or camera_joint_count: at most {LUMPED_MAX_READINGS}");
    }
    let cams = field!(slice(f.cameras, f.camera_count), "frame.cameras")?;
    if cams.len() > MAX_CAMERAS {
        return field!(Err(LumpedStatus::InvalidLength), "frame.camera_count: {} (at most {MAX_CAMERAS})", cams.len());
    }
    let time = match f.has_time {
        0 => None,
        1 => Some(f.time),
        h => return field!(Err(LumpedStatus::InvalidArgument), "frame.has_time: {h} (0 or 1)"),
    };
    let of = |x: &f64| Scalar::of(*x);
    let mut frame = OwnedFrame::new(j.iter().map(of), cj.iter().map(of), time).map_err(step_status)?;
    for (i, cam) in cams.iter().enumerate() {
        if cam.point_count > MAX_DETECTIONS || cam.edge_count > MAX_DETECTIONS || cam.keypoint_count > MAX_DETECTIONS {
            return field!(Err(LumpedStatus::TooManyDetections), "frame.cameras[{i}]: more than {MAX_DETECTIONS} of one kind");
        }
        let pts = field!(slice(cam.points, 2 * cam.point_count), "frame.cameras[{i}].points")?;
        let edges = field!(slice(cam.edges, 2 * cam.edge_count), "frame.cameras[{i}].edges")?;
        let kps = field!(slice(cam.keypoints, cam.keypoint_count), "frame.cameras[{i}].keypoints")?;
        let pair = |p: &[f64]| match p {
            [u, v] => [Scalar::of(*u), Scalar::of(*v)],
            _ => [Scalar::of(0.0); 2],
        };
        let keypoints = kps.iter().map(|k| KeypointDetection {
            id: k.id,
            uv: [Scalar::of(k.u), Scalar::of(k.v)],
            confidence: Scalar::of(k.confidence),
        });
        let added = frame.add_camera(pts.chunks_exact(2).map(pair), edges.chunks_exact(2).map(pair), keypoints);
        field!(added.map_err(step_status), "frame.cameras[{i}]")?;
    }
    Ok(frame)
}

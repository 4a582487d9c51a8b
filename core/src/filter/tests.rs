//! The tracker's unsafe paths on a scene small enough for Miri
//! (`cargo +nightly miri test -p lumped --lib filter::tests`, run by the
//! test command): `Tracker::init_in` over uninitialised memory gives the
//! tracker a by-value construction gives, bit for bit, and both step alike
//! (Miri reports any read of memory `init_in` left unwritten); the SIMD
//! dispatch of the particle loop runs whichever copy the processor takes.

use super::*;
use crate::camera::{Camera, Intrinsics, Rig};
use crate::features::{PointFeature, ToolModel};
use crate::kinematics::{DhChain, DhJoint, JointKind, Link};
use crate::se3::Pose;
use crate::lumped::Mount;
use core::mem::MaybeUninit;
use nalgebra::{Point3, Vector3};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

type Small = Tracker<f64, DhChain<f64>, 4, 2>;

const MARKERS: [[f64; 3]; 3] = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]];

/// Two revolute joints, three markers on the last link, one camera 0.2 m
/// away (the crate example's scene).
fn scene() -> (Scene<f64, DhChain<f64>>, Intrinsics<f64>) {
    let row = |alpha, a| DhJoint { kind: JointKind::Revolute, alpha, a, theta: 0.0, d: 0.0, offset: 0.0 };
    let robot = DhChain::new(&[row(0.0, 0.0), row(core::f64::consts::FRAC_PI_2, 0.05)]).unwrap();
    let mut model = ToolModel::new();
    for p in MARKERS {
        model.add_point(PointFeature { link: Link::Frame(2), position: Vector3::from(p) }).unwrap();
    }
    let k = Intrinsics { width: 640.0, height: 480.0, fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
    let mut rig = Rig::new();
    rig.add(Camera { intrinsics: k, camera_from_rig: Pose::identity() }).unwrap();
    let mount = Mount::Stationary { camera_from_base: Pose::translation(-0.045, 0.0, 0.2) };
    (Scene { robot, model, rig, mount, n_b: 1 }, k)
}

#[test]
fn init_in_over_uninitialised_memory_equals_by_value_and_steps_alike() {
    let (scene, k) = scene();
    let mut config = Config::paper_dvrk(Mode::LumpedJoints);
    config.joint_init_halfwidth = crate::bounded::collect([0.004, 0.004]);
    config.joint_walk_std = crate::bounded::collect([0.0025, 0.0025]);
    config.init_tries = 2;
    let mut rng_a = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut rng_b = rng_a.clone();
    let mut by_value = Small::with_particles(scene.clone(), config.clone(), 4, &mut rng_a).unwrap();
    // Uninitialised: Miri tracks every byte of it and fails on any read of
    // one `init_in` did not write.
    let mut slot = MaybeUninit::<Small>::uninit();
    let in_place = Small::init_in(&mut slot, scene.clone(), config, 4, &mut rng_b).unwrap();
    let q = [0.1, 0.3];
    let truth = Pose::translation(-0.05, 0.0, 0.2);
    let link = scene.robot.link_pose(0, Link::Frame(2), &q).unwrap();
    let seen = MARKERS.map(|p| k.project(&(truth * link * Point3::from(p))).unwrap());
    let cams = [CameraObservations { points: &seen, ..Default::default() }];
    let frame = Frame { joints: &q, cameras: &cams, ..Default::default() };
    for _ in 0..2 {
        let a = by_value.step(&frame, &mut rng_a).unwrap();
        let b = in_place.step(&frame, &mut rng_b).unwrap();
        assert_eq!(a.effective_particles.to_bits(), b.effective_particles.to_bits());
        assert_eq!(by_value.estimate().lumped.map(f64::to_bits), in_place.estimate().lumped.map(f64::to_bits));
        assert!(in_place.estimate().lumped.iter().all(|x| x.is_finite()));
    }
}

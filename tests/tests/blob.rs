//! The compact flash encoding (`lumped::blob`) written from a sample
//! sequence decodes to the same scene, settings and frames, and a run on it
//! gives the same estimates as a replay of the JSON sequence.

use lumped::blob::{Blob, BlobError};
use lumped::{DhChain, Frame, Mode, Tracker};
use lumped_tests::sequence;
use lumped_tools::replay::{replay, Options};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn blob_round_trips_and_runs_like_the_sequence() {
    // A stationary camera, and a camera on the ECM (with its readings'
    // white-noise model).
    for stem in ["psm_stationary_seed1", "psm_eye_in_hand_seed1"] {
        let mut seq = sequence(stem);
        let bytes = lumped_tools::blob::encode(&seq, Mode::LumpedJoints, 64, 7, 20).unwrap();
        let blob = Blob::parse(&bytes).unwrap();
        assert_eq!((blob.mode, blob.particles, blob.seed, blob.frame_count()), (Mode::LumpedJoints, 64, 7, 20));
        assert_eq!(blob.scene::<f32>().unwrap(), seq.scene::<f32>().unwrap(), "{stem}");
        assert_eq!(blob.config::<f32>().unwrap(), seq.config::<f32>(Mode::LumpedJoints).unwrap(), "{stem}");

        // Tracking the blob's frames equals replaying the first 20 frames in f32.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
        let mut t = Box::new(
            Tracker::<f32, DhChain<f32>, 64, 16>::with_particles(blob.scene().unwrap(), blob.config().unwrap(), blob.particles, &mut rng)
                .unwrap(),
        );
        let mut from_blob = Vec::new();
        for f in blob.frames::<f32>() {
            let f = f.unwrap();
            let obs = f.observations();
            t.step(&Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs, time: f.time }, &mut rng).unwrap();
            from_blob.push(t.estimate().lumped);
        }
        seq.frames.truncate(20);
        let r = replay(&seq, Options { mode: Mode::LumpedJoints, particles: Some(64), seed: 7, single_precision: true, threads: 1 }).unwrap();
        assert_eq!(from_blob.len(), r.estimates.len());
        for (a, b) in from_blob.iter().zip(&r.estimates) {
            assert_eq!(a.map(|x| x.to_bits()), b.lumped.map(|x| (x as f32).to_bits()), "{stem}");
        }
    }
}

#[test]
fn damaged_blobs_are_refused() {
    let seq = sequence("psm_stationary_seed1");
    let bytes = lumped_tools::blob::encode(&seq, Mode::Lumped, 64, 1, 5).unwrap();
    assert_eq!(Blob::parse(&bytes[..bytes.len() - 3]).unwrap_err(), BlobError::Truncated);
    let mut wrong = bytes.clone();
    wrong[0] = b'X';
    assert_eq!(Blob::parse(&wrong).unwrap_err(), BlobError::Magic);
    // A NaN where the first DH row's alpha is (after magic, version, mode,
    // n_b, particles, seed, row count, kind).
    let mut nan = bytes.clone();
    let at = 4 + 2 + 1 + 1 + 2 + 8 + 1 + 1;
    nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(Blob::parse(&nan).unwrap_err(), BlobError::Invalid);
    // Keypoints are not carried: a scene with them is refused, not cut short.
    let mut keypoints = seq.clone();
    let kp = lumped_tools::format::KeypointDesc { id: 1, link: lumped_tools::format::LinkRef::Index(5), position: [0.0; 3] };
    keypoints.header.robot.keypoints.push(kp);
    assert!(lumped_tools::blob::encode(&keypoints, Mode::Lumped, 64, 1, 5).is_err());
}

/// The C form of a blob is strict C11 also for a tool with no cylinders
/// (no empty initialiser: the list is a null pointer with count 0), and
/// carries the tool's own lists otherwise.
#[test]
fn c_source_is_strict_c11_with_and_without_cylinders() {
    let mut seq = sequence("psm_stationary_seed1");
    let dir = std::env::temp_dir().join(format!("lumped-c-source-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let include = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../include");
    for strip in [false, true] {
        if strip {
            seq.header.robot.cylinders.clear();
            for f in &mut seq.frames {
                f.edges.iter_mut().for_each(Vec::clear);
            }
        }
        let src = lumped_tools::blob::c_source(&seq, Mode::Lumped, 32, 1, 3).unwrap();
        assert_eq!(src.contains("seq_cylinders[]"), !strip);
        let file = dir.join(format!("sequence_{strip}.c"));
        std::fs::write(&file, format!("{src}\nint main(void) {{ LumpedConfig c; seq_config(&c); return (int)seq_setup.camera_count - 1 + (int)seq_frames[0].camera_count - 1; }}\n")).unwrap();
        let out = std::process::Command::new("gcc")
            .args(["-std=c11", "-pedantic-errors", "-Wall", "-Werror", "-fsyntax-only", "-I"])
            .arg(&include)
            .arg(&file)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
}

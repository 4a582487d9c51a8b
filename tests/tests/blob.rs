//! The compact flash encoding (`lumped::blob`): written from a sample
//! sequence it decodes to the same scene, settings and frames, and a run on
//! it gives the same estimates as a replay of the JSON sequence; written by
//! the core's encoder from a scene and settings of its own, it decodes to
//! them bit for bit; damaged bytes are refused.

use lumped::blob::{self, Blob, BlobError, EncodeError, SliceSink};
use lumped::{DhChain, FeatureCombination, KeypointCombination, Kinematics, Mode, OwnedFrame, Tracker};
use lumped_tests::sequence;
use lumped_tools::replay::{replay, Options};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn blob_round_trips_and_runs_like_the_sequence() {
    // A stationary camera, a camera on the ECM (with its readings'
    // white-noise model), and one camera with keypoints on the Baxter arm.
    for (stem, mode) in [
        ("psm_stationary_seed1", Mode::LumpedJoints),
        ("psm_eye_in_hand_seed1", Mode::LumpedJoints),
        ("baxter_keypoints_seed1", Mode::Lumped),
    ] {
        let mut seq = sequence(stem);
        let bytes = lumped_tools::blob::encode(&seq, mode, 64, 7, 20).unwrap();
        let blob = Blob::parse(&bytes).unwrap();
        assert_eq!((blob.mode, blob.particles, blob.seed, blob.frame_count()), (mode, 64, 7, 20));
        assert_eq!(blob.scene::<f32>().unwrap(), seq.scene::<f32>().unwrap(), "{stem}");
        // The firmware's settings: the header's, with the plain walk (a
        // `no_std` build has no guided walk), which the replay below uses too.
        assert!(seq.config::<f32>(mode).unwrap().guided_walk && !blob.config::<f32>().unwrap().guided_walk);
        plain_walk(&mut seq);
        assert_eq!(blob.config::<f32>().unwrap(), seq.config::<f32>(mode).unwrap(), "{stem}");
        let cameras = seq.header.cameras.len();
        for (got, want) in blob.frames::<f32>().zip(&seq.frames) {
            assert_eq!(got.unwrap(), want.owned::<f32>(cameras).unwrap(), "{stem}");
        }

        // Tracking the blob's frames equals replaying the first 20 frames in f32.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
        let mut t = Box::new(
            Tracker::<f32, DhChain<f32>, 64, 16>::with_particles(blob.scene().unwrap(), blob.config().unwrap(), blob.particles, &mut rng)
                .unwrap(),
        );
        let mut from_blob = Vec::new();
        for f in blob.frames::<f32>() {
            f.unwrap().with(|f| t.step(f, &mut rng)).unwrap();
            from_blob.push(t.estimate().lumped);
        }
        seq.frames.truncate(20);
        let r = replay(&seq, Options { mode, particles: Some(64), seed: 7, single_precision: true, threads: 1 }).unwrap();
        assert_eq!(from_blob.len(), r.estimates.len());
        for (a, b) in from_blob.iter().zip(&r.estimates) {
            assert_eq!(a.map(|x| x.to_bits()), b.lumped.map(|x| (x as f32).to_bits()), "{stem}");
        }
    }
}

/// The header's settings with the paper's plain walk, as a blob carries them.
fn plain_walk(seq: &mut lumped_tools::format::Sequence) {
    seq.header.filter.get_or_insert_with(Default::default).guided_walk = Some(false);
}

/// An `f64` blob holds the sequence's own doubles: it decodes to the scene,
/// settings and frames of the JSON in f64, bit for bit, and says it is wide.
#[test]
fn f64_blob_decodes_to_the_sequences_own_values() {
    for stem in ["psm_eye_in_hand_seed1", "baxter_keypoints_seed1"] {
        let mut seq = sequence(stem);
        plain_walk(&mut seq);
        let wide = lumped_tools::blob::encode_in::<f64>(&seq, Mode::LumpedJoints, 64, 3, 10).unwrap();
        let narrow = lumped_tools::blob::encode(&seq, Mode::LumpedJoints, 64, 3, 10).unwrap();
        let (b, n) = (Blob::parse(&wide).unwrap(), Blob::parse(&narrow).unwrap());
        assert!(b.is_wide() && !n.is_wide());
        assert!(wide.len() > narrow.len() * 3 / 2, "{} vs {}", wide.len(), narrow.len());
        assert_eq!(b.scene::<f64>().unwrap(), seq.scene::<f64>().unwrap(), "{stem}");
        assert_eq!(b.config::<f64>().unwrap(), seq.config::<f64>(Mode::LumpedJoints).unwrap(), "{stem}");
        let cameras = seq.header.cameras.len();
        for (got, want) in b.frames::<f64>().zip(&seq.frames) {
            assert_eq!(got.unwrap(), want.owned::<f64>(cameras).unwrap(), "{stem}");
        }
    }
}

/// The core's encoder, from a scene and settings that differ from the
/// sample's and the defaults in every value the blob carries (joint limits
/// with an open end, an infinite glitch bound, every combination and count
/// changed): the decoded scene and settings are the same values, bit for
/// bit, in f32; a fixed buffer that is too small is refused, not cut short.
#[test]
fn core_encoder_round_trips_every_setting() {
    let seq = sequence("psm_eye_in_hand_seed1");
    let mut scene = seq.scene::<f32>().unwrap();
    let readings = scene.robot.reading_count();
    let limits: Vec<(f32, f32)> = (0..readings).map(|k| (-1.0 - k as f32, if k == 2 { f32::INFINITY } else { 1.5 + k as f32 })).collect();
    scene.robot = scene.robot.clone().with_limits(&limits).unwrap();
    scene.model.keypoints.push(lumped::Keypoint { id: 70_000, link: lumped::Link::JAW_LEFT, position: [1e-3, -2e-3, 3e-3].into() }).unwrap();
    let mut c = seq.config::<f32>(Mode::AllUnknowns).unwrap();
    c.resample_threshold = 0.37;
    c.lumped_init_std[4] = 0.011;
    c.lumped_walk_std[1] = 0.0031;
    c.joint_init_halfwidth[0] = 0.0123;
    c.joint_walk_std[6] = 0.0061;
    c.camera_joint_init_halfwidth[3] = 0.0042;
    c.camera_joint_walk_std[2] = 0.0027;
    c.camera_joint_noise_std[1] = 0.0081;
    (c.point_gamma, c.point_max_cost, c.edge_gamma_rho, c.edge_gamma_phi) = (0.21, 3.9, 0.12, 41.0);
    (c.edge_max_cost, c.keypoint_gamma, c.keypoint_max_cost, c.keypoint_std) = (6.7, 4.5, 51.0, 2.25);
    c.keypoint_combination = KeypointCombination::Product;
    c.feature_combination = FeatureCombination::Sum;
    (c.lost_after, c.max_stages, c.stage_jitter) = (700, 7, 0.55);
    (c.init_tries, c.step_tries, c.noise_search) = (13, 3, 1000);
    c.reading_jump = [f32::INFINITY, 0.07];
    c.frame_period = 0.02;
    c.joint_motion_walk = 0.031;
    c.joint_error_spread = 0.577;
    c.lumped_motion_walk = 0.15;
    c.guided_walk = !c.guided_walk;
    c.threads = 4;
    let default = lumped::Config::<f32>::paper_dvrk(Mode::AllUnknowns);
    assert_ne!(c.keypoint_combination, default.keypoint_combination);
    assert_ne!(c.guided_walk, default.guided_walk);
    let frames: Vec<OwnedFrame<f32>> = seq.frames[..5].iter().map(|f| f.owned(2).unwrap()).collect();

    let mut bytes = Vec::new();
    let n = blob::encode(&scene, &c, 3000, u64::MAX - 5, frames.iter(), &mut bytes).unwrap();
    assert_eq!(n, bytes.len());
    let b = Blob::parse(&bytes).unwrap();
    assert_eq!((b.mode, b.particles, b.seed), (Mode::AllUnknowns, 3000, u64::MAX - 5));
    assert_eq!(b.scene::<f32>().unwrap(), scene);
    assert_eq!(b.config::<f32>().unwrap(), blob::carried(&c));
    assert_eq!(b.config::<f32>().unwrap().threads, 1);
    assert_eq!(b.frames::<f32>().map(Result::unwrap).collect::<Vec<_>>(), frames);

    // The same bytes into a buffer of exactly their size; one byte less is full.
    let mut exact = vec![0u8; n];
    let mut sink = SliceSink::new(&mut exact);
    blob::encode(&scene, &c, 3000, u64::MAX - 5, frames.iter(), &mut sink).unwrap();
    assert_eq!(sink.written(), &bytes[..]);
    let mut short = vec![0u8; n - 1];
    let r = blob::encode(&scene, &c, 3000, u64::MAX - 5, frames.iter(), &mut SliceSink::new(&mut short));
    assert_eq!(r, Err(EncodeError::Full));
    // What the format cannot hold is named.
    let mut wide = scene.clone();
    wide.model.points[0].position.x = f32::NAN;
    let r = blob::encode(&wide, &c, 64, 1, frames.iter(), &mut Vec::new());
    assert_eq!(r, Err(EncodeError::NotRepresentable("points.position")));
    let r = blob::encode(&scene, &c, 70_000, 1, frames.iter(), &mut Vec::new());
    assert_eq!(r, Err(EncodeError::TooMany("particles")));
}

/// Rewrites a blob's trailing CRC-32 after a deliberate change, with an
/// independent implementation (crc32fast).
fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn damaged_blobs_are_refused() {
    let seq = sequence("psm_stationary_seed1");
    let bytes = lumped_tools::blob::encode(&seq, Mode::Lumped, 64, 1, 5).unwrap();
    // The checksum is the IEEE CRC-32 of what precedes it.
    let mut same = bytes.clone();
    reseal(&mut same);
    assert_eq!(same, bytes);
    assert_eq!(Blob::parse(&bytes[..bytes.len() - 3]).unwrap_err(), BlobError::Truncated);
    let mut wrong = bytes.clone();
    wrong[0] = b'X';
    assert_eq!(Blob::parse(&wrong).unwrap_err(), BlobError::Magic);
    // One flipped bit anywhere after the preamble fails the checksum.
    for at in [11, bytes.len() / 2, bytes.len() - 5] {
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x10;
        assert_eq!(Blob::parse(&flipped).unwrap_err(), BlobError::Checksum, "byte {at}");
    }
    // A NaN where the first DH row's alpha is (after magic, version, width,
    // length, particles, seed, row count, kind), with a valid checksum.
    let mut nan = bytes.clone();
    let at = 4 + 2 + 1 + 4 + 2 + 8 + 1 + 1;
    nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal(&mut nan);
    assert_eq!(Blob::parse(&nan).unwrap_err(), BlobError::Invalid);
    // Bytes after the blob: refused as a blob, ignored in a flash region.
    let mut region = bytes.clone();
    region.extend_from_slice(&[0xFF; 64]);
    assert_eq!(Blob::parse(&region).unwrap_err(), BlobError::TrailingBytes);
    let b = Blob::parse_prefix(&region).unwrap();
    assert_eq!(b.frames::<f32>().count(), 5);
    // A length that claims bytes the structure does not use.
    let mut padded = bytes.clone();
    padded.splice(bytes.len() - 4..bytes.len() - 4, [0u8; 3]);
    let len = padded.len() as u32;
    padded[7..11].copy_from_slice(&len.to_le_bytes());
    reseal(&mut padded);
    assert_eq!(Blob::parse(&padded).unwrap_err(), BlobError::TrailingBytes);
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

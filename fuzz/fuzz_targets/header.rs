//! Any text as a sequence header, and as a robot description: parsing
//! never panics, and a header that parses gives a scene and settings that a
//! tracker either takes or refuses with a `SetupError`; a tracker it takes
//! has finite estimates after a frame with nothing seen.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lumped::{Frame, Kinematics, Mode};
use lumped_fuzz::{Fuzzed, Rng};
use lumped_formats::format::{parse_json, RobotDescription, Sequence};
use rand_core::SeedableRng;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(d) = parse_json::<RobotDescription>(text, 1) {
        let _ = d.chain::<f64>(1, "robot");
        let _ = d.model::<f32>(1, "robot");
    }
    let Ok(seq) = Sequence::parse(text) else { return };
    for mode in [Mode::Lumped, Mode::LumpedJoints, Mode::AllUnknowns] {
        let (Ok(scene), Ok(mut config)) = (seq.scene::<f64>(), seq.config::<f64>(mode)) else { continue };
        // Bounded work per input (the bounds themselves are checked at set-up).
        config.init_tries = config.init_tries.min(2);
        config.max_stages = config.max_stages.min(2);
        let q = vec![0.0; scene.robot.reading_count()];
        let cq = match &scene.mount {
            lumped::Mount::OnArm(a) => vec![0.0; a.arm.reading_count()],
            lumped::Mount::Stationary { .. } => vec![],
        };
        let mut rng = Rng::seed_from_u64(3);
        if let Ok(mut t) = f64::set_up(scene, config, 8, &mut rng) {
            if f64::step(&mut t, &Frame { joints: &q, camera_joints: &cq, ..Default::default() }, &mut rng).is_ok() {
                assert!(t.estimate().lumped.iter().all(|x| x.is_finite()));
            }
        }
    }
});

//! Any text as the frame lines of a sequence under a sample header (the
//! stationary da Vinci scene): reading never panics, every frame read is
//! taken or refused by a step, a refused step leaves the tracker's estimate
//! as it was, and no estimate is ever NaN.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lumped::Mode;
use lumped_fuzz::{Fuzzed, Rng};
use lumped_formats::format::Sequence;
use lumped_formats::format::SequenceReader;
use rand_core::SeedableRng;

const SAMPLE: &str = include_str!("../../data/sequences/psm_stationary_seed1.jsonl");

fuzz_target!(|data: &[u8]| {
    let header = SAMPLE.lines().next().unwrap_or_default();
    let mut text = Vec::with_capacity(header.len() + 1 + data.len());
    text.extend_from_slice(header.as_bytes());
    text.push(b'\n');
    text.extend_from_slice(data);
    let mut reader = SequenceReader::new(&text[..]).expect("the sample header");
    let seq = Sequence::of_header(reader.header().clone());
    let cameras = seq.header.cameras.len();
    let mut config = seq.config::<f64>(Mode::LumpedJoints).expect("the sample's settings");
    config.init_tries = 2;
    let mut rng = Rng::seed_from_u64(1);
    let mut t = f64::set_up(seq.scene().expect("the sample scene"), config, 16, &mut rng)
        .expect("set-up");
    for frame in reader.by_ref().take(16) {
        let Ok((_, f)) = frame else { break };
        let before = *t.estimate();
        match f.owned::<f64>(cameras).and_then(|o| o.with(|o| f64::step(&mut t, o, &mut rng))) {
            Ok(_) => {
                let e = t.estimate();
                assert!(e.lumped.iter().chain(e.joint_errors()).all(|x| x.is_finite()), "{e:?}");
            }
            Err(_) => assert_eq!(t.estimate().lumped, before.lumped),
        }
    }
});

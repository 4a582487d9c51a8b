//! Any bytes as a flash blob: `Blob::parse` and `parse_prefix` never panic,
//! what they accept decodes in f32 and f64, and a tracker set up from an
//! accepted blob steps through its frames with finite estimates. Each
//! input is also tried with its length and checksum fixed (else almost
//! every mutation stops at the checksum).
#![no_main]

use libfuzzer_sys::fuzz_target;
use lumped::blob::Blob;
use lumped_fuzz::{Fuzzed, Rng};
use rand_core::SeedableRng;

fn run<T: Fuzzed>(blob: &Blob<'_>) {
    let (Ok(scene), Ok(mut config)) = (blob.scene::<T>(), blob.config::<T>()) else { return };
    // Bounded work per input: few particles, few candidates.
    config.init_tries = config.init_tries.min(2);
    config.max_stages = config.max_stages.min(2);
    config.noise_search = config.noise_search.min(4);
    let mut rng = Rng::seed_from_u64(blob.seed);
    // For the failure message only (formatting per input would slow the search).
    let shown = (scene.clone(), config.clone());
    let Ok(mut t) = T::set_up(scene, config, blob.particles.clamp(1, 8), &mut rng) else { return };
    for f in blob.frames::<T>().take(8) {
        let f = f.expect("a parsed blob's frames decode");
        if f.with(|f| T::step(&mut t, f, &mut rng)).is_ok() {
            let e = t.estimate();
            assert!(e.lumped.iter().all(|x| x.is_finite()), "{:?}\n{:?}\n{f:?}", e.lumped, shown);
        }
    }
}

/// `data` with its length field and checksum made to fit it, so that the
/// fuzzer's mutations reach the decoder behind them.
fn resealed(data: &[u8]) -> Option<Vec<u8>> {
    let mut b = data.to_vec();
    let n = b.len().checked_sub(4).filter(|n| *n >= 11)?;
    let len = u32::try_from(b.len()).ok()?;
    b[7..11].copy_from_slice(&len.to_le_bytes());
    let crc = lumped::blob::checksum(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    Some(b)
}

fn check(data: &[u8]) {
    let exact = Blob::parse(data);
    let prefix = Blob::parse_prefix(data);
    // What `parse` accepts, `parse_prefix` accepts too.
    assert!(exact.is_err() || prefix.is_ok());
    if let Ok(blob) = prefix {
        assert!(blob.frames::<f64>().all(|f| f.is_ok()));
        run::<f32>(&blob);
        run::<f64>(&blob);
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if let Some(b) = resealed(data) {
        check(&b);
    }
});

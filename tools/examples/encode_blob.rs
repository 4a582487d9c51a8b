//! Writes a sequence blob for the firmware (`lumped::blob`):
//! `cargo run -p lumped-tools --example encode_blob -- SEQUENCE.jsonl OUT.bin [MODE] [PARTICLES] [SEED] [FRAMES]`
//! `[guided]` with MODE lumped, lumped-joints or all-unknowns. An OUT ending
//! in `.h` gets the same inputs as C initialisers for the C firmware
//! (`firmware/c`). `guided` keeps the header's guided walk (for a firmware
//! or C ABI built with feature `guide`: the Rust firmware's default, and
//! part of the C ABI's `embedded` variant); without it the blob carries the
//! plain walk.

use lumped::Mode;
use lumped_tools::format::Sequence;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 3 {
        eprintln!("usage: encode_blob SEQUENCE.jsonl OUT.bin [MODE] [PARTICLES] [SEED] [FRAMES] [guided]");
        std::process::exit(2);
    }
    let seq = Sequence::load(std::path::Path::new(&a[1])).unwrap_or_else(|e| panic!("{}: {e}", a[1]));
    let mode = match a.get(3) {
        None => Mode::Lumped,
        Some(m) => Mode::from_name(m).unwrap_or_else(|| panic!("unknown mode {m}")),
    };
    let num = |i: usize, d: u64| a.get(i).map_or(d, |s| s.parse().expect("a number"));
    let (particles, seed, frames) = (num(4, 64) as u16, num(5, 1), num(6, 10) as usize);
    let guided = a.get(7).map(String::as_str) == Some("guided");
    let bytes = if a[2].ends_with(".h") && guided {
        lumped_tools::blob::c_source_guided(&seq, mode, particles, seed, frames).unwrap().into_bytes()
    } else if a[2].ends_with(".h") {
        lumped_tools::blob::c_source(&seq, mode, particles, seed, frames).unwrap().into_bytes()
    } else if guided {
        lumped_tools::blob::encode_guided(&seq, mode, particles, seed, frames).unwrap()
    } else {
        lumped_tools::blob::encode(&seq, mode, particles, seed, frames).unwrap()
    };
    std::fs::write(&a[2], &bytes).unwrap();
    println!("wrote {} bytes to {}", bytes.len(), a[2]);
}

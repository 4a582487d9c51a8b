//! Prints the tracker's memory, `size_of::<Tracker<..>>()`, for the PSM
//! (7 readings) with a stationary camera or on the ECM (4 readings), per
//! configuration, with the smallest state capacity `S` each needs.
//!
//! `cargo run --release -p lumped-tools --example memory`

use lumped::{DhChain, Tracker};
use std::mem::size_of;

macro_rules! row {
    ($name:expr, $s:literal) => {{
        let kib = |b: usize| b as f64 / 1024.0;
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
            $name,
            $s,
            kib(size_of::<Tracker<f32, DhChain<f32>, 100, $s>>()),
            kib(size_of::<Tracker<f32, DhChain<f32>, 1000, $s>>()),
            kib(size_of::<Tracker<f64, DhChain<f64>, 100, $s>>()),
            kib(size_of::<Tracker<f64, DhChain<f64>, 1000, $s>>()),
        );
    }};
}

fn main() {
    println!("| configuration | S | f32, N = 100 (KiB) | f32, N = 1000 (KiB) | f64, N = 100 (KiB) | f64, N = 1000 (KiB) |");
    println!("|---|---|---|---|---|---|");
    row!("Lumped Error, stationary", 0);
    row!("Lumped Error, eye-in-hand (4 noise states)", 4);
    row!("Lumped Error + Observable Joints, stationary", 3);
    row!("Lumped Error + Observable Joints, eye-in-hand", 7);
    row!("All Unknowns, stationary", 7);
    row!("All Unknowns, eye-in-hand", 15);
    let fixed = size_of::<Tracker<f32, DhChain<f32>, 1, 0>>();
    println!("\nFixed part (scene, configuration, estimate), f32: {:.1} KiB", fixed as f64 / 1024.0);
}

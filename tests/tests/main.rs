//! The integration tests, as one test binary: every module below would
//! otherwise be its own executable, linking and instantiating the tracker
//! again (the test command is compile-bound). Run one group with
//! `cargo test -p lumped-tests --profile ci -- claim1::`.
//!
//! The step is compiled once per precision and joint-error capacity `S`
//! (the particle storage does not matter: the passes take slices), so the
//! trackers here all take `S` = 16 (`lumped_tools::replay::HOST_STATE`):
//! two more capacities (8 and 4) made this binary's build 3.3x longer
//! (289 -> 87 s alone on 2 cores).

mod blob;
mod c_clients;
mod claim1;
mod controller_rate;
mod cylinder_edges;
mod dvrk_files;
mod firmware_c_qemu;
mod firmware_qemu;
mod guided_walk;
mod keypoints;
mod kinematics_reference;
mod lumped_truth;
mod motion_walk;
mod properties;
mod reproduction;
mod robustness;
mod several_tools;
mod simulator;
mod threads_and_storage;
mod time;
mod tracking_accuracy;
mod wrong_mode;

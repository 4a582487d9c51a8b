//! The file formats of `lumped`, in one place for every binding: the
//! FORMATS.md sequences and robot descriptions (`format`: structs,
//! validation with the line and field of each error, conversion to the
//! core's scene and settings) and the dVRK's kinematics and arm
//! configuration files (`dvrk`).
//!
//! The C ABI's hosted build, the host tools (`lumped-tools`: simulator,
//! replay, evaluation, reproduction, the `lumped` program) and the Python
//! package depend on this crate; it depends only on the core and serde.
//! docs/FORMATS.md is the contract.

pub mod dvrk;
pub mod format;
pub mod multi;
mod json_line;
mod reader;

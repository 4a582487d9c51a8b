//! A compact binary form of a run: a scene (stationary camera or camera on
//! an arm), the filter settings, the particle count and seed, and frames,
//! for firmware that keeps a sequence in flash. [`encode`] writes it from
//! the core's own types (the host tools call it for a FORMATS.md sequence,
//! `lumped_tools::blob`); [`Blob::parse`] checks it and decodes it in any
//! precision, one frame at a time, without allocating.
//!
//! Little-endian; every *real* in the width of the scene it was encoded
//! from, `f32` or `f64` (frame times always `f64`); a *pose* is its
//! translation (3) and unit quaternion `w, x, y, z` (4); so a scene decodes
//! to itself bit for bit in its own precision. A *bound* is a real that may
//! be infinite (a reading's limit, `reading_jump`), never NaN. In order:
//! - `"LMPD"`, version `u16` (9; 5 to 8 are read too, see [`OLDEST_VERSION`]), the width of reals `u8` (4 or 8), the
//!   blob's length in bytes `u32` (everything, the checksum included);
//! - particles `u16`, seed `u64`;
//! - the robot as a *chain*: row count `u8`, per row kind `u8` (0 revolute,
//!   1 prismatic) and alpha, a, theta, d, offset; jaw `u8` (0 or 1); limits
//!   `u8` (0 none, 1 then `(min, max)` bounds per reading, jaw last);
//!   the end-effector offset (pose);
//! - n_b `u8`; points: count `u8`, per point link `i8` (`Link::code`: k >= 0
//!   frame k, -1 / -2 the jaws) and position (3); cylinders: count `u8`, per
//!   cylinder link `i8`, point (3), unit direction (3), radius; keypoints:
//!   count `u8`, per keypoint id `u32`, link `i8`, position (3);
//! - cameras: count `u8`, per camera width, height, fx, fy, cx, cy and
//!   camera_from_rig (pose); the mount `u8`: 0 and camera_from_base (pose),
//!   or 1 and the camera arm as a chain, camera_from_last_link and
//!   camera_base_from_base (poses);
//! - the settings ([`Config`]): mode `u8` (`Mode::code`), resample threshold,
//!   lumped init std (6), lumped walk std (6), then as *lists* (count `u8` +
//!   values) the joint init half-widths, joint walk std, camera-joint init
//!   half-widths, camera-joint walk std and camera-joint noise std; point
//!   gamma, point gate, edge gamma rho, edge gamma phi, edge gate, keypoint
//!   gamma, keypoint clip, keypoint std, keypoint combination `u8`, feature
//!   combination `u8` (their `code`s), lost-after `u16`, max stages `u8`,
//!   stage jitter, init tries `u8`, step tries `u8`, noise search `u16`,
//!   reading jump (2 bounds), frame period, joint motion walk (version 6),
//!   guided walk `u8` (0 or 1; version 7), joint error spread (version 8),
//!   Lumped Error motion walk (version 9).
//!   `threads` is not carried (a
//!   decoded configuration has 1);
//! - the frame count `u16` and per frame its time (`f64`, s), the readings
//!   and the camera-arm readings (lists) and, per camera of the rig, points
//!   and edges (each count `u8` + 2 reals per item) and keypoints (count
//!   `u8`, per item id `u32`, u, v, confidence);
//! - the CRC-32 (IEEE 802.3, as zlib's `crc32`) of every byte before it, `u32`.
//!
//! A blob must end where its length says: [`Blob::parse`] refuses bytes
//! after it, and [`Blob::parse_prefix`] reads a blob at the start of a
//! larger region (a flash partition) and ignores the rest of the region.

mod read;
mod write;

pub use read::{Blob, BlobError, Frames};
pub use write::{encode, EncodeError, Sink, SliceSink};

use crate::filter::Config;

/// The format version [`encode`] writes and [`Blob::parse`] reads.
pub const VERSION: u16 = 9;

/// The oldest format version [`Blob::parse`] still reads: version 5 is
/// version 6 without the motion walk, which decodes as 0 (the paper's
/// walk, what such a blob's runs used); versions 5 and 6 have no guided
/// walk, which decodes as off (their runs drew from the plain walk);
/// versions before 8 have no joint error spread, which decodes as 0 (the
/// unbounded walk their runs used); versions before 9 have no Lumped
/// Error motion walk, which decodes as 0 (the paper's walk).
pub const OLDEST_VERSION: u16 = 5;

/// Bytes before the run settings: magic, version, width of reals, length.
const PREAMBLE: usize = 4 + 2 + 1 + 4;

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bit by bit: no
/// table in flash, and a blob is checked once.
#[derive(Debug, Clone, Copy)]
struct Crc(u32);

impl Crc {
    const fn new() -> Self {
        Crc(0xFFFF_FFFF)
    }
    fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u32::from(b);
            for _ in 0..8 {
                let mask = (self.0 & 1).wrapping_neg();
                self.0 = (self.0 >> 1) ^ (0xEDB8_8320 & mask);
            }
        }
    }
    const fn value(self) -> u32 {
        !self.0
    }
}

/// The CRC-32 a blob ends with, of `bytes` (everything before it): for tools
/// that patch a blob, and for fuzzing past the checksum.
pub fn checksum(bytes: &[u8]) -> u32 {
    let mut c = Crc::new();
    c.update(bytes);
    c.value()
}

/// The settings a blob carries equal `c`'s but for `threads` (always 1 in a
/// decoded configuration): the comparison a round trip is checked with.
pub fn carried<T: Clone>(c: &Config<T>) -> Config<T> {
    Config { threads: 1, ..c.clone() }
}

#[cfg(test)]
mod tests {
    #[test]
    fn crc_is_the_ieee_check_value() {
        // The CRC-32 catalogue's check value for "123456789".
        assert_eq!(super::checksum(b"123456789"), 0xCBF4_3926);
    }
}

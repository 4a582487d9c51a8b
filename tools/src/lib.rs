//! Host tools for `lumped`: the FORMATS.md file formats, the replay of a
//! recorded sequence, and the `lumped` command-line program.

pub mod bench;
pub mod blob;
pub mod dvrk;
pub mod evaluate;
pub mod format;
pub mod plot;
pub mod replay;
pub mod reproduce;
pub mod sim;

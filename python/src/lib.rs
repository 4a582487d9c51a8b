//! The `lumped` Python package's extension module (`lumped._lumped`): the
//! tracker of the core library, the FORMATS.md sequences and the replay and
//! simulator of `lumped-tools`, with numpy arrays in and out.
//!
//! A thin layer: every input is converted and checked here (shapes, types,
//! finiteness of settings) or by the core (readings, detections, limits,
//! times), and every failure is a Python exception derived from
//! `ValueError`; a refused step leaves the tracker as it was, because the
//! core refuses a frame before it touches the particles or draws a random
//! number. Steps, replays and simulations release the GIL.

use pyo3::prelude::*;

mod convert;
mod correction;
mod errors;
mod sequence;
mod tools;
mod tracker;

pub use errors::{FormatError, FrameRefused, InputError, LumpedError, SetupError};

/// The configurations, by the names the CLI's `--mode` takes (`Mode::name`).
pub const MODES: [&str; 3] = [lumped::Mode::ALL[0].name(), lumped::Mode::ALL[1].name(), lumped::Mode::ALL[2].name()];

/// The core's mode for a CLI mode name.
fn mode(name: &str) -> PyResult<lumped::Mode> {
    lumped::Mode::from_name(name).ok_or_else(|| InputError::new_err(format!("unknown mode {name:?} ({})", MODES.join(", "))))
}

/// The CLI name of a mode.
fn mode_name(m: lumped::Mode) -> &'static str {
    m.name()
}

#[pymodule]
fn _lumped(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MODES", MODES.to_vec())?;
    m.add("SCENARIOS", sequence::SCENARIOS.to_vec())?;
    m.add("MAX_PARTICLES", lumped_tools::replay::MAX_PARTICLES)?;
    m.add("MAX_DETECTIONS", lumped::filter::MAX_DETECTIONS)?;
    m.add("LumpedError", py.get_type::<LumpedError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("SetupError", py.get_type::<SetupError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("FrameRefused", py.get_type::<FrameRefused>())?;
    m.add_class::<tracker::Tracker>()?;
    m.add_class::<tracker::Diagnostics>()?;
    m.add_class::<correction::Correction>()?;
    m.add_class::<correction::Corrector>()?;
    m.add_class::<sequence::Sequence>()?;
    m.add_class::<sequence::Replay>()?;
    m.add_function(wrap_pyfunction!(sequence::read_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(sequence::replay, m)?)?;
    m.add_function(wrap_pyfunction!(sequence::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(convert::jsonable, m)?)?;
    m.add_function(wrap_pyfunction!(tools::step_tools, m)?)?;
    m.add_function(wrap_pyfunction!(tools::replay_tools, m)?)?;
    m.add_function(wrap_pyfunction!(tools::share_shake, m)?)?;
    Ok(())
}

//! The package's exceptions: all `ValueError`s, one class per kind of
//! failure, with the messages the CLI gives.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(lumped, LumpedError, PyValueError, "Base of every error the lumped package raises (a ValueError).");
create_exception!(
    lumped,
    FormatError,
    LumpedError,
    "A header, sequence, robot description or dVRK file that cannot be read; the message names the line and field."
);
create_exception!(lumped, SetupError, LumpedError, "The tracker rejected the scene or the settings.");
create_exception!(
    lumped,
    InputError,
    LumpedError,
    "An argument of the wrong shape, type or value (a mode, a link, a particle count, an array)."
);
create_exception!(
    lumped,
    FrameRefused,
    LumpedError,
    "The tracker refused a frame (wrong reading count, NaN, a reading outside its limits, a time that goes back...). \
     The tracker is left exactly as it was. `reason` holds the core's name for the cause (e.g. 'OutsideLimits')."
);

/// A format error, with the message `lumped replay` prints after the file name.
pub fn format(e: lumped_formats::format::FormatError) -> PyErr {
    FormatError::new_err(e.to_string())
}

/// A setup error, worded as `lumped replay` words it.
pub fn setup(e: lumped::filter::SetupError) -> PyErr {
    SetupError::new_err(format!("the tracker rejected the scene: {e}"))
}

/// A replay that could not run.
pub fn replay(e: lumped_tools::replay::ReplayError) -> PyErr {
    use lumped_tools::replay::ReplayError as R;
    match e {
        R::Format(e) => format(e),
        R::Setup(e) => setup(e),
        R::TooManyParticles(_) => InputError::new_err(e.to_string()),
        R::Output(e) => pyo3::exceptions::PyOSError::new_err(e.to_string()),
    }
}

/// A refused frame, worded as `lumped replay` words it, with `reason` set.
pub fn refused(py: Python<'_>, e: lumped::filter::StepError) -> PyErr {
    let err = FrameRefused::new_err(format!("frame refused: {e}"));
    // Setting an attribute on a fresh exception object cannot fail short of
    // memory exhaustion; the message carries the reason in any case.
    let _ = err.value(py).setattr("reason", format!("{e:?}"));
    err
}

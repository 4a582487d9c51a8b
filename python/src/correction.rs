//! Corrected poses at the controller's rate (`lumped::Corrector`): a
//! tracker's `correction()` is a small frozen value, its `corrector()` the
//! kinematics and camera mount; `Corrector.camera_from_end_effector`
//! applies one to newer readings without touching the tracker, from any
//! thread.

use crate::convert;
use crate::errors::InputError;
use lumped::se3::rows_from_pose;
use lumped::{DhChain, Link, PoseError};
use lumped_tools::replay::HOST_STATE;
use pyo3::prelude::*;

pub(crate) type CoreCorrection = lumped::Correction<f64, HOST_STATE>;

/// What a step learned (Tracker.correction()): the Lumped Error, the tracked
/// joint errors and the frame's camera-arm readings. Apply it to newer
/// readings with Tracker.corrector().
#[pyclass(module = "lumped", frozen)]
#[derive(Clone, Copy)]
pub struct Correction {
    pub(crate) core: CoreCorrection,
}

#[pymethods]
impl Correction {
    /// [wx, wy, wz, bx, by, bz]: axis-angle (rad), translation (m).
    #[getter]
    fn lumped<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.core.lumped.to_vec())
    }

    /// The tracked joint errors (the mode's order).
    #[getter]
    fn joint_errors<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.core.joint_errors().to_vec())
    }

    /// The camera-arm readings of the correction's frame (empty for a
    /// stationary camera): the default camera readings of a pose call.
    #[getter]
    fn camera_joints<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.core.camera_joints().to_vec())
    }

    /// False before the tracker took a frame (a zero correction:
    /// calibration only).
    #[getter]
    fn started(&self) -> bool {
        self.core.started
    }

    fn __repr__(&self) -> String {
        format!("Correction(started={}, joint_errors={})", if self.core.started { "True" } else { "False" }, self.core.joint_errors().len())
    }
}

/// A tracker's kinematics and camera mount (Tracker.corrector()): applies a
/// Correction to newer readings. Never changes; safe to share between
/// threads while the tracker steps on another.
#[pyclass(module = "lumped", frozen)]
pub struct Corrector {
    pub(crate) core: lumped::Corrector<f64, DhChain<f64>>,
}

fn pose_error(e: PoseError) -> PyErr {
    InputError::new_err(match e {
        PoseError::WrongReadingCount => "joints: not one per tool reading",
        PoseError::WrongCameraReadingCount => "camera_joints: not one per camera-arm reading",
        PoseError::WrongCorrection => "correction: from a tracker in another configuration",
        PoseError::NotFinite => "a reading or the correction is NaN or infinite, or the pose would be",
        PoseError::NoSuchLink => "link: before frame n_b or not on the robot",
    })
}

#[pymethods]
impl Corrector {
    /// camera_from_end_effector(correction, joints, camera_joints=None) ->
    /// 4x4: the corrected end effector in the rig camera frame for tool
    /// readings `joints`. `camera_joints` (on a camera arm) defaults to the
    /// correction's frame's, which keeps the camera where that image put
    /// it (right while the arm holds still, and when its readings carry
    /// white noise); pass the newest while the camera arm moves.
    #[pyo3(signature = (correction, joints, camera_joints = None))]
    fn camera_from_end_effector<'py>(
        &self,
        py: Python<'py>,
        correction: &Correction,
        joints: &Bound<'_, PyAny>,
        camera_joints: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.pose(py, correction, joints, camera_joints, None)
    }

    /// camera_from_link(correction, joints, link, camera_joints=None) ->
    /// 4x4: as camera_from_end_effector for `link` (frame index from n_b
    /// on, "jaw_left", "jaw_right", "end_effector").
    #[pyo3(signature = (correction, joints, link, camera_joints = None))]
    fn camera_from_link<'py>(
        &self,
        py: Python<'py>,
        correction: &Correction,
        joints: &Bound<'_, PyAny>,
        link: &Bound<'_, PyAny>,
        camera_joints: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let l = crate::tracker::link(link)?;
        self.pose(py, correction, joints, camera_joints, l)
    }

    /// Tool readings a pose call takes.
    #[getter]
    fn reading_count(&self) -> usize {
        self.core.reading_count()
    }

    /// Camera-arm readings a pose call takes (0: stationary camera).
    #[getter]
    fn camera_reading_count(&self) -> usize {
        self.core.camera_reading_count()
    }
}

impl Corrector {
    fn pose<'py>(
        &self,
        py: Python<'py>,
        correction: &Correction,
        joints: &Bound<'_, PyAny>,
        camera_joints: Option<&Bound<'_, PyAny>>,
        link: Option<Link>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = convert::vector(joints, "joints")?;
        let c = &correction.core;
        let qc = match camera_joints {
            Some(x) => convert::vector(x, "camera_joints")?,
            None => c.camera_joints().to_vec(),
        };
        let p = match link {
            None => self.core.camera_from_end_effector(c, &q, &qc),
            Some(l) => self.core.camera_from_link(c, &q, &qc, l),
        }
        .map_err(pose_error)?;
        convert::mat4(py, &rows_from_pose(&p))
    }
}

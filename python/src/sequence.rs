//! Sequences (FORMATS.md), `replay` and `simulate`, as numpy arrays.

use crate::convert;
use crate::errors::{self, InputError};
use lumped_formats::format::{FrameDesc, Rows};
use lumped_tools::replay::Options;
use lumped_tools::sim::Scenario;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// The simulator's scenarios, by the names `lumped simulate --scenario` takes.
pub const SCENARIOS: [&str; 4] = ["stationary", "eye-in-hand", "baxter", "baxter-paper-sum"];

use lumped_tools::sim::MAX_STEPS;

/// A FORMATS.md sequence: a header and frames, with ground truth where the
/// file has it.
///
/// Arrays over frames: `t` (n,), `joints` (n, readings), `camera_joints`
/// (n, camera readings), `truth_camera_from_end_effector` (n, 4, 4),
/// `truth_joints` (n, readings), `truth_lumped` (n, 6), NaN where a frame
/// has no truth. `header` is the first line as a dict; `frame(i)` gives
/// frame i as the keyword arguments of `Tracker.step`.
#[pyclass(module = "lumped", frozen)]
pub struct Sequence {
    pub(crate) inner: lumped_formats::format::Sequence,
}

/// `(n, m)` array of per-frame rows, NaN for frames without one.
fn rows_over<'py>(py: Python<'py>, frames: &[FrameDesc], m: usize, get: impl Fn(&FrameDesc) -> Option<Vec<f64>>) -> PyResult<Bound<'py, PyAny>> {
    let mut flat = Vec::with_capacity(frames.len() * m);
    for f in frames {
        match get(f).filter(|v| v.len() == m) {
            Some(v) => flat.extend(v),
            None => flat.extend(std::iter::repeat_n(f64::NAN, m)),
        }
    }
    convert::mat(py, flat, frames.len(), m)
}

fn flat16(m: &Rows) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

#[pymethods]
impl Sequence {
    /// Sequence.from_jsonl(text): parses a sequence's JSON Lines text.
    #[staticmethod]
    fn from_jsonl(text: &str) -> PyResult<Self> {
        lumped_formats::format::Sequence::parse(text).map(|inner| Self { inner }).map_err(errors::format)
    }

    /// The sequence as JSON Lines text (what `lumped replay` reads).
    fn to_jsonl(&self) -> String {
        self.inner.to_jsonl()
    }

    /// save(path): writes the sequence as a FORMATS.md file.
    fn save(&self, path: std::path::PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_jsonl())
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display())))
    }

    fn __len__(&self) -> usize {
        self.inner.frames.len()
    }

    /// The header (line 1) as a dict: what `Tracker(header)` takes.
    #[getter]
    fn header<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner.header).map_err(|e| InputError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Calibrated cameras.
    #[getter]
    fn cameras(&self) -> usize {
        self.inner.header.cameras.len()
    }

    /// Frame times (s), shape (n,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.inner.frames.iter().map(|f| f.t).collect())
    }

    /// The tool's readings per frame, shape (n, readings).
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.header.robot.reading_count();
        rows_over(py, &self.inner.frames, m, |f| Some(f.joints.clone()))
    }

    /// The camera arm's readings per frame, shape (n, camera readings).
    #[getter]
    fn camera_joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.header.camera_arm.as_ref().map_or(0, |a| a.robot.reading_count());
        rows_over(py, &self.inner.frames, m, |f| Some(f.camera_joints.clone()))
    }

    /// True end effector in the rig camera frame, shape (n, 4, 4); NaN without truth.
    #[getter]
    fn truth_camera_from_end_effector<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = rows_over(py, &self.inner.frames, 16, |f| f.truth.as_ref()?.camera_from_end_effector.as_ref().map(flat16))?;
        a.call_method1("reshape", ((self.inner.frames.len(), 4, 4),))
    }

    /// True joint values, shape (n, readings); NaN without truth.
    #[getter]
    fn truth_joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.header.robot.reading_count();
        rows_over(py, &self.inner.frames, m, |f| f.truth.as_ref()?.joints.clone())
    }

    /// True Lumped Error [w; b] for the header's n_b, shape (n, 6); NaN without truth.
    #[getter]
    fn truth_lumped<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rows_over(py, &self.inner.frames, 6, |f| f.truth.as_ref()?.lumped.map(|l| l.to_vec()))
    }

    /// frame(i) -> dict: frame i as Tracker.step's keyword arguments
    /// (joints, camera_joints, points, edges, keypoints, t), so that
    /// `tracker.step(**seq.frame(i))` steps it.
    fn frame<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.frames.len();
        let k = if i < 0 { i + n as isize } else { i };
        let f = usize::try_from(k)
            .ok()
            .and_then(|k| self.inner.frames.get(k))
            .ok_or_else(|| pyo3::exceptions::PyIndexError::new_err(format!("frame {i} of {n}")))?;
        let cams = self.inner.header.cameras.len();
        let pairs = |lists: &Vec<Vec<[f64; 2]>>| -> PyResult<Bound<'py, PyList>> {
            let per: PyResult<Vec<Bound<'py, PyAny>>> = (0..cams)
                .map(|c| {
                    let l = lists.get(c).map_or(&[][..], Vec::as_slice);
                    convert::mat(py, l.iter().flatten().copied().collect(), l.len(), 2)
                })
                .collect();
            PyList::new(py, per?)
        };
        let kps: PyResult<Vec<Bound<'py, PyTuple>>> = (0..cams)
            .map(|c| {
                let l = f.keypoints.get(c).map_or(&[][..], Vec::as_slice);
                let ids = numpy::PyArray1::from_vec(py, l.iter().map(|k| i64::from(k.id)).collect()).into_any();
                let uv = convert::mat(py, l.iter().flat_map(|k| [k.u, k.v]).collect(), l.len(), 2)?;
                let conf = convert::vec1(py, l.iter().map(|k| k.confidence).collect());
                PyTuple::new(py, [ids, uv, conf])
            })
            .collect();
        let d = PyDict::new(py);
        d.set_item("joints", convert::vec1(py, f.joints.clone()))?;
        d.set_item("camera_joints", convert::vec1(py, f.camera_joints.clone()))?;
        d.set_item("points", pairs(&f.points)?)?;
        d.set_item("edges", pairs(&f.edges)?)?;
        d.set_item("keypoints", PyList::new(py, kps?)?)?;
        d.set_item("t", f.t)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let h = &self.inner.header;
        let mount = if h.camera_arm.is_some() { "camera on an arm" } else { "stationary camera" };
        format!("Sequence({} frames, robot {:?}, {} cameras, {mount}, n_b={})", self.inner.frames.len(), h.robot.name, h.cameras.len(), h.n_b)
    }
}

/// read_sequence(path) -> Sequence: reads a FORMATS.md sequence file.
#[pyfunction]
pub fn read_sequence(path: std::path::PathBuf) -> PyResult<Sequence> {
    let inner = lumped_formats::format::Sequence::load(&path).map_err(|e| errors::FormatError::new_err(format!("{}: {e}", path.display())))?;
    Ok(Sequence { inner })
}

/// What a replay produced: one row per frame.
///
/// `t` (n,), `camera_from_end_effector` (n, 4, 4), `lumped` (n, 6),
/// `joint_errors` (n, k), `effective_particles` (n,), `step_us` (n,),
/// `updated` and `lost` (n,) bools; `refused`: (frame index, message) of
/// the frames the tracker refused (their estimate is carried over).
#[pyclass(module = "lumped", frozen, get_all)]
pub struct Replay {
    /// Frame times (s).
    pub t: Py<PyAny>,
    /// Tracked end effector in the rig camera frame.
    pub camera_from_end_effector: Py<PyAny>,
    /// Tracked Lumped Error [w; b].
    pub lumped: Py<PyAny>,
    /// Tracked joint errors in the mode's order.
    pub joint_errors: Py<PyAny>,
    /// Effective sample size after each update.
    pub effective_particles: Py<PyAny>,
    /// Time of each step (us).
    pub step_us: Py<PyAny>,
    /// Whether the frame's detections weighed the particles.
    pub updated: Py<PyAny>,
    /// Whether the tool was reported lost.
    pub lost: Py<PyAny>,
    /// Refused frames: (index, message).
    pub refused: Vec<(usize, String)>,
}

#[pymethods]
impl Replay {
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.t.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("Replay({} frames, {} refused)", self.__len__(py)?, self.refused.len()))
    }
}

/// replay(sequence, *, mode="lumped", particles=None, seed=0, threads=1, single_precision=False) -> Replay
///
/// Runs a sequence (a Sequence or a path) through the tracker as
/// `lumped replay` does, with the same estimates. The GIL is released while
/// it runs.
#[pyfunction]
#[pyo3(signature = (sequence, *, mode = "lumped", particles = None, seed = 0, threads = 1, single_precision = false))]
pub fn replay(
    py: Python<'_>,
    sequence: &Bound<'_, PyAny>,
    mode: &str,
    particles: Option<usize>,
    seed: u64,
    threads: usize,
    single_precision: bool,
) -> PyResult<Replay> {
    let loaded;
    let seq = match sequence.cast::<Sequence>() {
        Ok(s) => &s.get().inner,
        Err(_) => {
            loaded = read_sequence(sequence.extract()?)?;
            &loaded.inner
        }
    };
    if particles == Some(0) {
        return Err(InputError::new_err("particles: 0; a tracker takes at least 1"));
    }
    convert::threads(threads)?;
    let opts = Options { mode: crate::mode(mode)?, particles, seed, single_precision, threads };
    let r = py.detach(|| lumped_tools::replay::replay(seq, opts)).map_err(errors::replay)?;
    replay_object(py, &r.estimates, r.refused.iter().map(|(i, e)| (*i, format!("frame refused: {e}"))).collect())
}

/// The Python value of a replay's estimate lines.
pub(crate) fn replay_object(py: Python<'_>, e: &[lumped_formats::format::EstimateLine], refused: Vec<(usize, String)>) -> PyResult<Replay> {
    let n = e.len();
    let k = e.first().map_or(0, |x| x.joint_errors.len());
    let bools = |f: &dyn Fn(&lumped_formats::format::EstimateLine) -> bool| -> PyResult<Py<PyAny>> {
        Ok(numpy::PyArray1::from_vec(py, e.iter().map(f).collect::<Vec<bool>>()).into_any().unbind())
    };
    let poses = convert::mat(py, e.iter().flat_map(|x| flat16(&x.camera_from_end_effector)).collect(), n, 16)?;
    Ok(Replay {
        t: convert::vec1(py, e.iter().map(|x| x.t).collect()).unbind(),
        camera_from_end_effector: poses.call_method1("reshape", ((n, 4, 4),))?.unbind(),
        lumped: convert::mat(py, e.iter().flat_map(|x| x.lumped).collect(), n, 6)?.unbind(),
        joint_errors: convert::mat(py, e.iter().flat_map(|x| x.joint_errors.clone()).collect(), n, k)?.unbind(),
        effective_particles: convert::vec1(py, e.iter().map(|x| x.effective_particles).collect()).unbind(),
        step_us: convert::vec1(py, e.iter().map(|x| x.step_us).collect()).unbind(),
        updated: bools(&|x| x.updated)?,
        lost: bools(&|x| x.lost)?,
        refused,
    })
}

/// simulate(scenario="stationary", *, seed=1, steps=140) -> Sequence
///
/// One simulated trial of the paper's experiments with ground truth, as
/// `lumped simulate` writes it (scenarios: SCENARIOS).
#[pyfunction]
#[pyo3(signature = (scenario = "stationary", *, seed = 1, steps = 140))]
pub fn simulate(py: Python<'_>, scenario: &str, seed: u64, steps: usize) -> PyResult<Sequence> {
    let sc = Scenario::parse(scenario)
        .ok_or_else(|| InputError::new_err(format!("unknown scenario {scenario:?} ({})", SCENARIOS.join(", "))))?;
    if !(1..=MAX_STEPS).contains(&steps) {
        return Err(InputError::new_err(format!("steps: {steps}; 1 to {MAX_STEPS}")));
    }
    Ok(Sequence { inner: py.detach(|| sc.simulate(seed, steps)) })
}

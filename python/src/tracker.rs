//! `lumped.Tracker`: the particle filter of the core, over numpy arrays.
//!
//! The tracker is the one `lumped replay` runs (`lumped::HeapTracker` in
//! f64 with [`HOST_STATE`] joint-error slots, seeded Xoshiro256++), built from
//! the same FORMATS.md header through the same loaders, so that the same
//! frames give the same estimates bit for bit.

use crate::convert::{self, is_ndarray};
use crate::errors::{self, InputError};
use lumped::filter::{KeypointDetection, OwnedFrame};
use lumped::se3::{pose_from_rows, rows_from_pose};
use lumped::{DhChain, HeapTracker, Kinematics, Link};
use lumped_formats::format::{FilterDesc, Sequence, SequenceReader};
use lumped_tools::replay::{HOST_STATE, MAX_PARTICLES};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{json, Value};

type Core = HeapTracker<f64, DhChain<f64>, HOST_STATE>;

/// What one step did (the core's `Diagnostics`).
#[pyclass(module = "lumped", frozen, get_all)]
#[derive(Debug, Clone, Copy)]
pub struct Diagnostics {
    /// Effective sample size after the update, before any re-sampling.
    pub effective_particles: f64,
    /// ln of the weighted mean likelihood of the frame (relative).
    pub log_likelihood: f64,
    /// Points associated by the best particle, over all cameras.
    pub points_associated: u16,
    /// Edges associated by the best particle.
    pub edges_associated: u16,
    /// Keypoints with a projection for the best particle.
    pub keypoints_used: u16,
    /// Whether the particles were re-sampled.
    pub resampled: bool,
    /// Update stages used (0: no update).
    pub stages: u8,
    /// Whether any feature weighed the particles (False: predicted only).
    pub updated: bool,
    /// Detections skipped: outside the image, unknown keypoint ids.
    pub skipped_detections: u16,
    /// Whether the tool is reported lost.
    pub lost: bool,
    /// Whether the readings were set aside as a glitch (Config.reading_jump).
    pub outlier_readings: bool,
    /// The estimate's fit to the frame in [0, 1]: the share of the features
    /// it should explain that it does (1 when too little to judge).
    pub fit: f64,
    /// Whether the fit averaged over about lost_after frames is below 0.35
    /// (a converged wrong mode): the tool is then reported lost.
    pub poor_fit: bool,
}

#[pymethods]
impl Diagnostics {
    fn __repr__(&self) -> String {
        format!(
            "Diagnostics(effective_particles={:.1}, log_likelihood={:.3}, points_associated={}, edges_associated={}, \
             keypoints_used={}, resampled={}, stages={}, updated={}, skipped_detections={}, lost={}, outlier_readings={}, \
             fit={:.3}, poor_fit={})",
            self.effective_particles,
            self.log_likelihood,
            self.points_associated,
            self.edges_associated,
            self.keypoints_used,
            py_bool(self.resampled),
            self.stages,
            py_bool(self.updated),
            self.skipped_detections,
            py_bool(self.lost),
            py_bool(self.outlier_readings),
            self.fit,
            py_bool(self.poor_fit)
        )
    }
}

fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

impl From<lumped::filter::Diagnostics<f64>> for Diagnostics {
    fn from(d: lumped::filter::Diagnostics<f64>) -> Self {
        Self {
            effective_particles: d.effective_particles,
            log_likelihood: d.log_likelihood,
            points_associated: d.points_associated,
            edges_associated: d.edges_associated,
            keypoints_used: d.keypoints_used,
            resampled: d.resampled,
            stages: d.stages,
            updated: d.updated,
            skipped_detections: d.skipped_detections,
            lost: d.lost,
            outlier_readings: d.outlier_readings,
            fit: d.fit,
            poor_fit: d.poor_fit,
        }
    }
}

/// The Lumped Error particle filter for one tool.
///
/// `header` is a FORMATS.md sequence header: a dict, or JSON text (a whole
/// sequence file's text works too; its first line is read). `mode` is one
/// of MODES ("lumped", "lumped-joints", "all-unknowns"); `particles` None
/// takes the header's suggestion, else 1000; `settings` override the
/// header's `filter` block by its key names (point_gamma=..., reading_jump=
/// [rad, m], ...), over the core's da Vinci defaults. Same header, mode,
/// particles and seed give the estimates `lumped replay` gives.
///
/// Also: Tracker.from_robot(...) (a robot description plus cameras and
/// mount) and Tracker.from_dvrk(...) (the dVRK's arm configuration files).
///
/// Threads: use a tracker from one thread at a time; a call from another
/// thread while a step runs raises RuntimeError and leaves the step alone.
/// Different trackers are independent and step in parallel.
#[pyclass(module = "lumped")]
pub struct Tracker {
    core: Box<Core>,
    rng: Xoshiro256PlusPlus,
    seed: u64,
    cameras: usize,
    last: Option<Diagnostics>,
    skipped_keys: Vec<String>,
}

/// The setting names a header's `filter` block takes (and `**settings`).
fn setting_names() -> Vec<String> {
    match serde_json::to_value(FilterDesc::default()) {
        Ok(Value::Object(m)) => m.keys().filter(|k| *k != "particles").cloned().collect(),
        _ => Vec::new(),
    }
}

/// `header` with `settings` (Python keyword arguments) merged over its
/// `filter` block; unknown names are an `InputError`, not silently dropped.
fn with_settings(mut header: Value, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Value> {
    let Some(settings) = settings.filter(|s| !s.is_empty()) else {
        return Ok(header);
    };
    let known = setting_names();
    let given = convert::json(settings.as_any(), "settings")?;
    let Value::Object(given) = given else {
        return Err(InputError::new_err("settings: not a mapping"));
    };
    let obj = header.as_object_mut().ok_or_else(|| errors::FormatError::new_err("header: not a JSON object"))?;
    let filter = obj.entry("filter").or_insert_with(|| json!({}));
    if filter.is_null() {
        *filter = json!({});
    }
    let filter = filter.as_object_mut().ok_or_else(|| errors::FormatError::new_err("filter: not a JSON object"))?;
    for (k, v) in given {
        if !known.contains(&k) {
            return Err(InputError::new_err(format!("unknown setting {k:?}; the settings are: {}", known.join(", "))));
        }
        filter.insert(k, v);
    }
    Ok(header)
}

/// The sequence (header only) of a header value: the loaders' checks and
/// messages, as for a file's line 1.
fn header_sequence(header: &Value) -> PyResult<Sequence> {
    let text = serde_json::to_string(header).map_err(|e| errors::FormatError::new_err(e.to_string()))?;
    Sequence::parse(&text).map_err(errors::format)
}

/// The tracker of a header: scene and configuration from the FORMATS.md
/// loaders, `robot` (dVRK files) in place of the header's chain.
pub(crate) fn build(
    py: Python<'_>,
    seq: &Sequence,
    robot: Option<DhChain<f64>>,
    mode: &str,
    particles: Option<usize>,
    seed: u64,
    threads: usize,
) -> PyResult<Tracker> {
    let mode = crate::mode(mode)?;
    let n = particles.unwrap_or_else(|| seq.suggested_particles());
    if n == 0 || n > MAX_PARTICLES {
        return Err(InputError::new_err(format!("particles: {n}; a tracker takes 1 to {MAX_PARTICLES}")));
    }
    crate::convert::threads(threads)?;
    let mut scene = seq.scene::<f64>().map_err(errors::format)?;
    if let Some(r) = robot {
        scene.robot = r;
    }
    let mut config = seq.config::<f64>(mode).map_err(errors::format)?;
    config.threads = threads;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    // Drawing 10^6 particles takes a while: without the GIL.
    let core = py.detach(|| Core::on_heap(scene, config, n, &mut rng)).map_err(errors::setup)?;
    Ok(Tracker { core: Box::new(core), rng, seed, cameras: seq.header.cameras.len(), last: None, skipped_keys: Vec::new() })
}

/// A link from Python: a frame index (0 is the base), "jaw_left",
/// "jaw_right"; `end_effector` is handled by the callers.
pub(crate) fn link(obj: &Bound<'_, PyAny>) -> PyResult<Option<Link>> {
    if let Ok(k) = obj.extract::<i64>() {
        return u8::try_from(k)
            .map(|k| Some(Link::Frame(k)))
            .map_err(|_| InputError::new_err(format!("link {k}: a frame index 0..255, \"jaw_left\", \"jaw_right\" or \"end_effector\"")));
    }
    match obj.extract::<String>().as_deref() {
        Ok("end_effector") => Ok(None),
        Ok("jaw_left") => Ok(Some(Link::JAW_LEFT)),
        Ok("jaw_right") => Ok(Some(Link::JAW_RIGHT)),
        _ => Err(InputError::new_err(format!(
            "link {}: a frame index, \"jaw_left\", \"jaw_right\" or \"end_effector\"",
            obj.repr()?
        ))),
    }
}

fn point3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<lumped::nalgebra::Point3<f64>> {
    let v = convert::vector(obj, what)?;
    match v.as_slice() {
        [x, y, z] => Ok(lumped::nalgebra::Point3::new(*x, *y, *z)),
        _ => Err(InputError::new_err(format!("{what}: 3 numbers are needed, not {}", v.len()))),
    }
}

/// The robot description of a dVRK chain (rows, jaw, tooltip), for the
/// header's checks and counts; the tracker then uses the chain itself,
/// which also carries the files' joint limits.
fn description_of(chain: &DhChain<f64>, features: Option<&Value>) -> PyResult<Value> {
    let rows: Vec<Value> = chain
        .rows()
        .iter()
        .map(|r| {
            let kind = match r.kind {
                lumped::JointKind::Revolute => "revolute",
                lumped::JointKind::Prismatic => "prismatic",
            };
            json!({"type": kind, "alpha": r.alpha, "a": r.a, "theta": r.theta, "d": r.d, "offset": r.offset})
        })
        .collect();
    let mut robot = json!({"name": "dvrk", "joints": rows, "end_effector": {"offset": rows_from_pose(&chain.end_effector_offset())}});
    if chain.has_symmetric_jaw() {
        robot["gripper"] = json!({"type": "symmetric_jaw"});
    }
    if let Some(f) = features {
        let f = f.as_object().ok_or_else(|| InputError::new_err("features: a dict with points, cylinders, keypoints"))?;
        for (k, v) in f {
            if !["points", "cylinders", "keypoints"].contains(&k.as_str()) {
                return Err(InputError::new_err(format!("features: unknown key {k:?} (points, cylinders, keypoints)")));
            }
            robot[k] = v.clone();
        }
    }
    Ok(robot)
}

/// A header from its parts (keyword arguments of from_robot / from_dvrk).
fn header_from_parts(
    robot: Value,
    cameras: &Bound<'_, PyAny>,
    n_b: usize,
    camera_from_base: Option<&Bound<'_, PyAny>>,
    camera_arm: Option<&Bound<'_, PyAny>>,
    camera_base_from_base: Option<&Bound<'_, PyAny>>,
) -> PyResult<Value> {
    let mut h = json!({
        "format": "lumped-sequence", "version": 1, "robot": robot, "n_b": n_b,
        "cameras": convert::json(cameras, "cameras")?,
    });
    if let Some(m) = camera_from_base {
        h["camera_from_base"] = json!(convert::rows(m, "camera_from_base")?);
    }
    if let Some(a) = camera_arm {
        h["camera_arm"] = convert::json(a, "camera_arm")?;
    }
    if let Some(m) = camera_base_from_base {
        h["camera_base_from_base"] = json!(convert::rows(m, "camera_base_from_base")?);
    }
    Ok(h)
}

impl Tracker {
    /// A step's keyword arguments as the core's frame for this tracker's
    /// cameras (`Tracker.step`, `step_tools`).
    #[allow(clippy::too_many_arguments)] // the Python signature's keywords
    pub(crate) fn frame_of(
        &self,
        py: Python<'_>,
        joints: &Bound<'_, PyAny>,
        points: Option<&Bound<'_, PyAny>>,
        edges: Option<&Bound<'_, PyAny>>,
        keypoints: Option<&Bound<'_, PyAny>>,
        camera_joints: Option<&Bound<'_, PyAny>>,
        t: Option<f64>,
    ) -> PyResult<OwnedFrame<f64>> {
        let joints = convert::vector(joints, "joints")?;
        let camera_joints = match camera_joints {
            Some(c) if !c.is_none() => convert::vector(c, "camera_joints")?,
            _ => Vec::new(),
        };
        let cams = self.cameras;
        let points = convert::per_camera(points, cams, "points", is_ndarray, convert::pairs)?;
        let edges = convert::per_camera(edges, cams, "edges", is_ndarray, convert::pairs)?;
        let one_kp = |o: &Bound<'_, PyAny>| o.is_instance_of::<PyTuple>();
        let keypoints: Vec<Vec<KeypointDetection<f64>>> = convert::per_camera(keypoints, cams, "keypoints", one_kp, convert::keypoints)?;
        // A list past the tracker's capacity is refused as a step refuses it.
        let mut frame = OwnedFrame::new(joints, camera_joints, t).map_err(|e| errors::refused(py, e))?;
        for ((p, e), k) in points.into_iter().zip(edges).zip(keypoints).take(cams) {
            frame.add_camera(p, e, k).map_err(|e| errors::refused(py, e))?;
        }
        Ok(frame)
    }

    /// The core tracker and its random stream, for a step.
    pub(crate) fn parts_mut(&mut self) -> (&mut Core, &mut Xoshiro256PlusPlus) {
        (&mut self.core, &mut self.rng)
    }

    /// The core tracker.
    pub(crate) fn core(&self) -> &Core {
        &self.core
    }

    /// Keeps a step's diagnostics as `last_diagnostics`.
    pub(crate) fn record(&mut self, d: lumped::filter::Diagnostics<f64>) -> Diagnostics {
        let d = Diagnostics::from(d);
        self.last = Some(d);
        d
    }

    fn pose_or_none<'py>(py: Python<'py>, p: Option<lumped::Pose<f64>>) -> PyResult<Option<Bound<'py, PyAny>>> {
        p.map(|p| convert::mat4(py, &rows_from_pose(&p))).transpose()
    }

    /// The base pose the control helpers work in; an error before the first frame.
    fn virtual_base(&self) -> PyResult<lumped::Pose<f64>> {
        self.core.camera_from_virtual_base().ok_or_else(|| InputError::new_err("no frame has been accepted yet"))
    }
}

#[pymethods]
impl Tracker {
    #[new]
    #[pyo3(signature = (header, *, mode = "lumped", particles = None, seed = 0, threads = 1, **settings))]
    fn new(
        py: Python<'_>,
        header: &Bound<'_, PyAny>,
        mode: &str,
        particles: Option<usize>,
        seed: u64,
        threads: usize,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let value = match header.extract::<String>() {
            // JSON text, or a whole sequence file's text: its header, read
            // as a file's is (a byte-order mark, `\r\n`, blank lines, the
            // line limit; errors with the line and field).
            Ok(text) => {
                let reader = SequenceReader::new(text.as_bytes()).map_err(errors::format)?;
                serde_json::to_value(reader.header()).map_err(|e| errors::FormatError::new_err(format!("line 1: {e}")))?
            }
            Err(_) => convert::json(header, "header")?,
        };
        let seq = header_sequence(&with_settings(value, settings)?)?;
        build(py, &seq, None, mode, particles, seed, threads)
    }

    /// Tracker.from_robot(robot, cameras, *, n_b, camera_from_base=None,
    /// camera_arm=None, camera_base_from_base=None, mode="lumped",
    /// particles=None, seed=0, threads=1, **settings)
    ///
    /// A tracker for a robot description (FORMATS.md "Robot description": a
    /// dict with DH `joints`, optional `gripper`, `end_effector`, `points`,
    /// `cylinders`, `keypoints`) seen by `cameras` (a list of FORMATS.md
    /// camera dicts: width, height, fx, fy, cx, cy, camera_from_rig).
    /// Stationary camera: `camera_from_base` (4x4, T^c_b-); camera on an
    /// arm: `camera_arm` (dict: robot, camera_from_last_link) and
    /// `camera_base_from_base` (4x4).
    #[classmethod]
    #[pyo3(signature = (robot, cameras, *, n_b, camera_from_base = None, camera_arm = None, camera_base_from_base = None,
                        mode = "lumped", particles = None, seed = 0, threads = 1, **settings))]
    #[allow(clippy::too_many_arguments)]
    fn from_robot(
        _cls: &Bound<'_, pyo3::types::PyType>,
        py: Python<'_>,
        robot: &Bound<'_, PyAny>,
        cameras: &Bound<'_, PyAny>,
        n_b: usize,
        camera_from_base: Option<&Bound<'_, PyAny>>,
        camera_arm: Option<&Bound<'_, PyAny>>,
        camera_base_from_base: Option<&Bound<'_, PyAny>>,
        mode: &str,
        particles: Option<usize>,
        seed: u64,
        threads: usize,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let robot = convert::json(robot, "robot")?;
        let h = header_from_parts(robot, cameras, n_b, camera_from_base, camera_arm, camera_base_from_base)?;
        let seq = header_sequence(&with_settings(h, settings)?)?;
        build(py, &seq, None, mode, particles, seed, threads)
    }

    /// Tracker.from_dvrk(arm_config, *, cameras, n_b, features=None,
    /// share=None, tool=None, camera_from_base=None, camera_arm=None,
    /// camera_base_from_base=None, mode="lumped", particles=None, seed=0,
    /// threads=1, **settings)
    ///
    /// A tracker whose kinematics come from a dVRK arm configuration file
    /// (sawIntuitiveResearchKit's `share/arm/*.json`: its `kinematic` file,
    /// its `tool` through `share/tool/index.json`; `share` defaults to the
    /// file's folder's parent; `tool` ("NAME:MODEL[version]") overrides the
    /// file's), with the files' joint limits. `features` holds the
    /// FORMATS.md feature lists (`points`, `cylinders`, `keypoints`); the
    /// cameras and mount are as in from_robot. Keys of the files the loader
    /// skipped are in `skipped_keys` and raise a UserWarning each.
    #[classmethod]
    #[pyo3(signature = (arm_config, *, cameras, n_b, features = None, share = None, tool = None, camera_from_base = None,
                        camera_arm = None, camera_base_from_base = None, mode = "lumped", particles = None, seed = 0,
                        threads = 1, **settings))]
    #[allow(clippy::too_many_arguments)]
    fn from_dvrk(
        _cls: &Bound<'_, pyo3::types::PyType>,
        py: Python<'_>,
        arm_config: std::path::PathBuf,
        cameras: &Bound<'_, PyAny>,
        n_b: usize,
        features: Option<&Bound<'_, PyAny>>,
        share: Option<std::path::PathBuf>,
        tool: Option<String>,
        camera_from_base: Option<&Bound<'_, PyAny>>,
        camera_arm: Option<&Bound<'_, PyAny>>,
        camera_base_from_base: Option<&Bound<'_, PyAny>>,
        mode: &str,
        particles: Option<usize>,
        seed: u64,
        threads: usize,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let share = share.unwrap_or_else(|| lumped_formats::dvrk::share_of(&arm_config));
        let robot =
            lumped_formats::dvrk::load_arm::<f64>(&share, &arm_config, tool.as_deref()).map_err(errors::format)?;
        let features = features.map(|f| convert::json(f, "features")).transpose()?;
        let desc = description_of(&robot.chain, features.as_ref())?;
        let h = header_from_parts(desc, cameras, n_b, camera_from_base, camera_arm, camera_base_from_base)?;
        let seq = header_sequence(&with_settings(h, settings)?)?;
        let mut t = build(py, &seq, Some(robot.chain), mode, particles, seed, threads)?;
        let warn = py.import("warnings")?;
        for k in &robot.skipped {
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            warn.call_method1("warn", (format!("dVRK loader skipped key {k}"), category, 2))?;
        }
        t.skipped_keys = robot.skipped;
        Ok(t)
    }

    /// step(joints, points=None, edges=None, keypoints=None, camera_joints=None, t=None) -> Diagnostics
    ///
    /// One frame. `joints`: the tool's readings (jaw last); `camera_joints`:
    /// the camera arm's. Detections per camera, a list with one entry per
    /// camera (or one array for camera 0): `points` (n, 2) pixels; `edges`
    /// (n, 2) Hough lines (rho px, theta rad); `keypoints` tuples (ids, uv
    /// (n, 2), confidences). `t` (s) must increase from frame to frame.
    /// Raises FrameRefused (the tracker unchanged) for a frame the core
    /// refuses, InputError for arrays of the wrong shape. The GIL is
    /// released during the step.
    #[pyo3(signature = (joints, points = None, edges = None, keypoints = None, camera_joints = None, t = None))]
    #[allow(clippy::too_many_arguments)] // the Python signature's keywords
    fn step(
        &mut self,
        py: Python<'_>,
        joints: &Bound<'_, PyAny>,
        points: Option<&Bound<'_, PyAny>>,
        edges: Option<&Bound<'_, PyAny>>,
        keypoints: Option<&Bound<'_, PyAny>>,
        camera_joints: Option<&Bound<'_, PyAny>>,
        t: Option<f64>,
    ) -> PyResult<Diagnostics> {
        let frame = self.frame_of(py, joints, points, edges, keypoints, camera_joints, t)?;
        let (core, rng) = (&mut self.core, &mut self.rng);
        let d = py.detach(|| frame.with(|f| core.step(f, rng))).map_err(|e| errors::refused(py, e))?;
        Ok(self.record(d))
    }

    /// reinitialize(seed=None): fresh particles from the initial
    /// distribution (after the tool was lost, say); `seed` restarts the
    /// random stream as a new tracker with that seed would.
    #[pyo3(signature = (seed = None))]
    fn reinitialize(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(s);
            self.seed = s;
        }
        self.core.reinitialize(&mut self.rng);
        self.last = None;
    }

    /// The tracked Lumped Error T_L as a 4x4 array.
    #[getter]
    fn lumped_error<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::mat4(py, &rows_from_pose(&self.core.lumped_pose()))
    }

    /// The tracked Lumped Error as [w; b] (axis-angle rad, translation m), shape (6,).
    #[getter]
    fn lumped_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.core.estimate().lumped.to_vec())
    }

    /// The tracked joint errors (the mode's order: tool readings, then the camera arm's).
    #[getter]
    fn joint_errors<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::vec1(py, self.core.estimate().joint_errors().to_vec())
    }

    /// correction() -> Correction: what the estimate corrects, as a frozen
    /// value to hand to a control thread after each step (apply it to newer
    /// readings with corrector()).
    fn correction(&self) -> crate::correction::Correction {
        crate::correction::Correction { core: self.core.correction() }
    }

    /// corrector() -> Corrector: the kinematics and camera mount, copied
    /// once, for poses at the controller's rate.
    fn corrector(&self) -> crate::correction::Corrector {
        crate::correction::Corrector { core: self.core.corrector() }
    }

    /// The corrected end effector in the rig camera frame (4x4) for the
    /// last accepted frame's readings; None before the first.
    #[getter]
    fn camera_from_end_effector<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        Self::pose_or_none(py, self.core.camera_from_end_effector())
    }

    /// The calibrated camera-from-base with the Lumped Error, T^c_b- T_L (4x4):
    /// the virtual base the control helpers work in; None before the first frame.
    #[getter]
    fn camera_from_virtual_base<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        Self::pose_or_none(py, self.core.camera_from_virtual_base())
    }

    /// camera_from_link(link) -> 4x4 or None: the corrected pose of `link`
    /// (frame index, "jaw_left", "jaw_right", "end_effector") in the rig
    /// camera frame; None before the first frame or for a link before n_b.
    fn camera_from_link<'py>(&self, py: Python<'py>, link: &Bound<'_, PyAny>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match self::link(link)? {
            None => Self::pose_or_none(py, self.core.camera_from_end_effector()),
            Some(l) => Self::pose_or_none(py, self.core.camera_from_link(l)),
        }
    }

    /// forward_kinematics(link, joints) -> 4x4: `link`'s pose in the robot
    /// base for readings `joints`, without any correction (for rendering,
    /// simulation and checks).
    fn forward_kinematics<'py>(&self, py: Python<'py>, link: &Bound<'_, PyAny>, joints: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q = convert::vector(joints, "joints")?;
        let robot = &self.core.scene().robot;
        if q.len() != robot.reading_count() {
            return Err(InputError::new_err(format!("joints: {} readings, the robot has {}", q.len(), robot.reading_count())));
        }
        if q.iter().any(|x| !x.is_finite()) {
            return Err(InputError::new_err("joints: NaN or infinite"));
        }
        let p = match self::link(link)? {
            None => robot.end_effector_pose(0, &q),
            Some(l) => robot.link_pose(0, l, &q).ok_or_else(|| InputError::new_err(format!("link {}: not on this robot", link.repr().map(|r| r.to_string()).unwrap_or_default())))?,
        };
        convert::mat4(py, &rows_from_pose(&p))
    }

    /// position_step(goal, end_effector, max_step) -> (target, error): the
    /// paper's position controller (eq:position_controller_error,
    /// eq:position_controller). `goal` is p^c_g in the camera frame (3,),
    /// `end_effector` b^e_t from forward kinematics of the raw readings in
    /// the robot base (3,); returns the next end-effector target in the base,
    /// at most `max_step` m away, and the remaining distance.
    fn position_step<'py>(
        &self,
        py: Python<'py>,
        goal: &Bound<'_, PyAny>,
        end_effector: &Bound<'_, PyAny>,
        max_step: f64,
    ) -> PyResult<(Bound<'py, PyAny>, f64)> {
        let base = self.virtual_base()?;
        let (g, e) = (point3(goal, "goal")?, point3(end_effector, "end_effector")?);
        let s = lumped::control::position_step(&base, &g, &e, max_step)
            .map_err(|e| InputError::new_err(format!("position_step: {e:?} (goal, end_effector finite; max_step > 0)")))?;
        Ok((convert::vec1(py, vec![s.target.x, s.target.y, s.target.z]), s.error))
    }

    /// orientation_target(goal_rotation) -> 3x3: the end-effector rotation to
    /// command in the robot base, (R^c_b- R_L)^-1 R^c_g, for a camera-frame
    /// goal rotation (3x3).
    fn orientation_target<'py>(&self, py: Python<'py>, goal_rotation: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let base = self.virtual_base()?;
        let (v, shape) = convert::array(goal_rotation, "goal_rotation")?;
        if shape != [3, 3] {
            return Err(InputError::new_err(format!("goal_rotation: a 3x3 array is needed, not shape {shape:?}")));
        }
        let mut m = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        for (row, src) in m.iter_mut().zip(v.chunks_exact(3)) {
            row[..3].copy_from_slice(src);
        }
        let goal = pose_from_rows(&m).map_err(|e| InputError::new_err(format!("goal_rotation: not a rotation ({e:?})")))?;
        let r = lumped::control::orientation_target(&base, &goal.rotation).to_rotation_matrix();
        let flat: Vec<f64> = (0..9).map(|i| r[(i / 3, i % 3)]).collect();
        convert::mat(py, flat, 3, 3)
    }

    /// The effective sample size after the last accepted step (N before any).
    #[getter]
    fn effective_particles(&self) -> f64 {
        self.last.map_or(self.core.particle_count() as f64, |d| d.effective_particles)
    }

    /// The last accepted step's diagnostics (None before any).
    #[getter]
    fn last_diagnostics(&self) -> Option<Diagnostics> {
        self.last
    }

    /// Whether the tracker reports the tool lost.
    #[getter]
    fn lost(&self) -> bool {
        self.core.is_lost()
    }

    /// Particles in use.
    #[getter]
    fn particles(&self) -> usize {
        self.core.particle_count()
    }

    /// The configuration's name (one of MODES).
    #[getter]
    fn mode(&self) -> &'static str {
        crate::mode_name(self.core.config().mode)
    }

    /// The seed the random stream started from.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The n_b the model is evaluated at (0 under All Unknowns).
    #[getter]
    fn n_b(&self) -> usize {
        self.core.effective_n_b()
    }

    /// Calibrated cameras.
    #[getter]
    fn cameras(&self) -> usize {
        self.cameras
    }

    /// Readings per frame of the tool (jaw last).
    #[getter]
    fn reading_count(&self) -> usize {
        self.core.scene().robot.reading_count()
    }

    /// Keys of dVRK files the loader skipped (from_dvrk; empty otherwise).
    #[getter]
    fn skipped_keys(&self) -> Vec<String> {
        self.skipped_keys.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Tracker(mode='{}', particles={}, seed={}, cameras={}, n_b={}, lost={})",
            self.mode(),
            self.particles(),
            self.seed,
            self.cameras,
            self.n_b(),
            py_bool(self.lost())
        )
    }
}

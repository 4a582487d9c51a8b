//! Simulated experiments (paper, "Experiments" and Appendix "da Vinci
//! Simulation Details"): scenes that write docs/FORMATS.md sequences
//! with ground truth, so every tool that reads a recorded sequence (replay,
//! evaluate, reproduce) reads a simulated one the same way.
//!
//! - [`dvrk`]: the PSM with the large needle driver, seen by a stationary
//!   stereo endoscope or by one the ECM holds;
//! - [`baxter`]: the 7-DoF Baxter arm seen by one RGB camera through
//!   labelled keypoints, with backlash in its joints;
//! - [`detect`]: the image side: pinhole projection, the shaft's occluding
//!   contours and the detector's noise, written independently of the
//!   filter's own observation code so the two check each other.
//!
//! A scene is a pure function of its seed.

pub mod baxter;
pub mod detect;
pub mod dvrk;
pub mod two_psm;
mod ik;

use crate::format::{FrameDesc, Header, Rows, Sequence};
use lumped::nalgebra::{UnitQuaternion, Vector3};
use lumped::rng::{normal, unit};
use lumped::se3::{pose_from_vector, rows_from_pose};
use lumped::Pose;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Frames per trial (Appendix "da Vinci Simulation Details": 140 time steps).
pub const STEPS: usize = 140;

/// The most frames a simulated sequence kept in memory has (about 55
/// minutes at 30 frames/s, 1-2 KB a frame): [`Scenario::simulate`],
/// `lumped reproduce`, Python's `simulate`.
pub const MAX_STEPS: usize = 100_000;

/// The most frames `lumped simulate` writes ([`Scenario::simulate_to`]
/// streams them: memory does not grow with the count): about 3.9 days at
/// 30 frames/s, some 15 GB of text.
pub const MAX_STREAM_STEPS: usize = 10_000_000;

/// Where a simulation puts what it makes, as it makes it: the header
/// first, then each frame.
pub trait Sink {
    /// The sequence's header.
    fn header(&mut self, header: &Header) -> std::io::Result<()>;
    /// The next frame.
    fn frame(&mut self, frame: FrameDesc) -> std::io::Result<()>;
}

/// A sequence in memory.
#[derive(Default)]
pub struct Collect(pub Option<Sequence>);

impl Sink for Collect {
    fn header(&mut self, header: &Header) -> std::io::Result<()> {
        self.0 = Some(Sequence::of_header(header.clone()));
        Ok(())
    }
    fn frame(&mut self, frame: FrameDesc) -> std::io::Result<()> {
        if let Some(s) = self.0.as_mut() {
            s.frames.push(frame);
        }
        Ok(())
    }
}

/// JSON Lines written as they come (what [`Sequence::to_jsonl`] writes).
pub struct JsonLines<W: std::io::Write>(pub W);

impl<W: std::io::Write> Sink for JsonLines<W> {
    fn header(&mut self, header: &Header) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.0, header)?;
        self.0.write_all(b"\n")
    }
    fn frame(&mut self, frame: FrameDesc) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.0, &frame)?;
        self.0.write_all(b"\n")
    }
}

/// A sink that edits the header on its way to `inner`.
struct EditHeader<'a, F: Fn(&mut Header)>(&'a mut dyn Sink, F);

impl<F: Fn(&mut Header)> Sink for EditHeader<'_, F> {
    fn header(&mut self, header: &Header) -> std::io::Result<()> {
        let mut h = header.clone();
        (self.1)(&mut h);
        self.0.header(&h)
    }
    fn frame(&mut self, frame: FrameDesc) -> std::io::Result<()> {
        self.0.frame(frame)
    }
}

/// Frame period (s): the sample sequences' 30 Hz.
pub const DT: f64 = 1.0 / 30.0;

/// The simulator's random source (a scene is a pure function of its seed).
pub type SimRng = Xoshiro256PlusPlus;

/// The paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// da Vinci PSM, stationary stereo endoscope.
    Stationary,
    /// da Vinci PSM, stereo endoscope held by the ECM.
    EyeInHand,
    /// Baxter-like 7-DoF arm, one RGB camera, keypoints combined as
    /// independent detections.
    Baxter,
    /// The same Baxter-like scenes, the keypoints combined by the paper's
    /// sum (eq:pf_observation_model_markers_DNN as printed).
    BaxterPaperSum,
}

impl Scenario {
    /// Every scenario, in the order the reproduction reports them.
    pub const ALL: [Scenario; 4] = [Scenario::Stationary, Scenario::EyeInHand, Scenario::Baxter, Scenario::BaxterPaperSum];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Stationary => "stationary",
            Scenario::EyeInHand => "eye-in-hand",
            Scenario::Baxter => "baxter",
            Scenario::BaxterPaperSum => "baxter-paper-sum",
        }
    }

    /// A title for tables and plots.
    pub fn title(self) -> &'static str {
        match self {
            Scenario::Stationary => "da Vinci, stationary camera",
            Scenario::EyeInHand => "da Vinci, camera on the ECM",
            Scenario::Baxter => "Baxter-like arm, keypoints as a learned detector's",
            Scenario::BaxterPaperSum => "Baxter-like arm, keypoints by the paper's sum",
        }
    }

    /// The scenario a command-line name names.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.name() == s)
    }

    /// The scene for trial `seed`, `steps` frames long, in memory.
    pub fn simulate(self, seed: u64, steps: usize) -> Sequence {
        let mut out = Collect::default();
        self.simulate_to(seed, steps, &mut out).expect("collecting in memory does not fail");
        out.0.expect("a simulation writes its header")
    }

    /// The same scene into `sink`, frame by frame; the sink's errors end it.
    pub fn simulate_to(self, seed: u64, steps: usize, sink: &mut dyn Sink) -> std::io::Result<()> {
        match self {
            Scenario::Stationary => dvrk::simulate_to(&dvrk::Params::paper(), false, seed, steps, sink),
            Scenario::EyeInHand => dvrk::simulate_to(&dvrk::Params::paper(), true, seed, steps, sink),
            Scenario::Baxter => baxter::simulate_to(&baxter::Params::default(), seed, steps, sink),
            Scenario::BaxterPaperSum => {
                let sum = |h: &mut Header| {
                    if let Some(f) = h.filter.as_mut() {
                        f.keypoint_combination = Some("sum".into());
                    }
                };
                baxter::simulate_to(&baxter::Params::default(), seed, steps, &mut EditHeader(sink, sum))
            }
        }
    }
}

/// The RNG for one trial of one scene: distinct streams per scene so that
/// seed 1 of two scenes are not correlated.
pub fn trial_rng(scene: u64, seed: u64) -> SimRng {
    use rand_core::SeedableRng;
    SimRng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ scene)
}

/// U(lo, hi).
pub fn uniform(rng: &mut SimRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * unit::<f64, _>(rng)
}

/// A unit vector uniform on the sphere: polar angle arccos(u), u ~ U(-1, 1),
/// azimuth ~ U(0, 2 pi). The paper's Appendix prints the axis as
/// `[sin(phi) cos(theta), sin(phi) sin(theta), cos(phi)]` with theta = arccos(u)
/// and phi ~ U(0, 2 pi), the two angles' roles swapped, which is not uniform;
/// the text says "uniformly sampled", so the angles take the uniform roles here.
pub fn uniform_axis(rng: &mut SimRng) -> Vector3<f64> {
    let polar = uniform(rng, -1.0, 1.0).acos();
    let azimuth = uniform(rng, 0.0, std::f64::consts::TAU);
    Vector3::new(polar.sin() * azimuth.cos(), polar.sin() * azimuth.sin(), polar.cos())
}

/// One step of the end effector's orientation random walk: a rotation by an
/// angle ~ U(0, `max_angle`) about a uniform axis.
pub fn rotation_step(rng: &mut SimRng, max_angle: f64) -> UnitQuaternion<f64> {
    let angle = uniform(rng, 0.0, max_angle);
    UnitQuaternion::from_scaled_axis(uniform_axis(rng) * angle)
}

/// A calibration error T^{b-}_b drawn as the paper does
/// (eq:simulated_hand_eye_noise_1): axis-angle and translation ~ N(0, Sigma),
/// `variance` = the diagonal of Sigma in rad^2 and m^2.
pub fn calibration_error(rng: &mut SimRng, variance: &[f64; 6]) -> Pose<f64> {
    let x = variance.map(|v| normal::<f64, _>(rng, 0.0, v.sqrt()));
    pose_from_vector(&x)
}

/// A pose as file rows.
pub fn rows(p: &Pose<f64>) -> Rows {
    rows_from_pose(p)
}

/// A camera looking from `eye` towards `target`, its x axis as close to
/// `right` as the view allows: the camera's pose in the frame of the inputs.
pub fn look_at(eye: &Vector3<f64>, target: &Vector3<f64>, right: &Vector3<f64>) -> Pose<f64> {
    let z = (target - eye).normalize();
    let x = (right - z * right.dot(&z)).normalize();
    let y = z.cross(&x);
    let r = lumped::nalgebra::Matrix3::from_columns(&[x, y, z]);
    let rot = UnitQuaternion::from_matrix(&r);
    Pose::from_parts(lumped::nalgebra::Translation3::from(*eye), rot)
}

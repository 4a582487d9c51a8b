//! The paper's evaluation as one job (`lumped reproduce`): trials of each
//! simulated scene under calibration only and the three filter
//! configurations, the errors the paper reports, tables and plots.
//!
//! Metrics (paper, "Experiments"): the end effector's position error
//! `|b - b^|` and orientation error `|log(R R^-1)|` in the camera frame, per
//! frame; a trial's converged error is their mean over the last 40 frames
//! (frames 100-139 of 140). Joint errors compare the tracked correction of
//! a reading (zero when a configuration does not track it) with the true
//! one, `q - q~`. Under All Unknowns the tracked base error is compared
//! with the true calibration error T^{b-}_b, which the truth implies.

use crate::evaluate::{pose_error, pose_of_rows, replay_poses};
use crate::format::Sequence;
use crate::replay::{replay, Options, ReplayError};
use crate::sim::Scenario;
use lumped::kinematics::Kinematics;
use lumped::se3::pose_from_vector;
use lumped::{DhChain, Mode, Pose, Scene};
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// What is compared, in table order: `None` is calibration only.
pub const CONFIGS: [(&str, Option<Mode>); 4] = [
    ("calibration only", None),
    ("All Unknowns", Some(Mode::AllUnknowns)),
    ("Lumped Error", Some(Mode::Lumped)),
    ("Lumped Error + Observable Joints", Some(Mode::LumpedJoints)),
];

/// Frames a trial's converged error averages: the last 40.
pub fn converged_frames(steps: usize) -> Range<usize> {
    steps.saturating_sub(40)..steps
}

/// Run settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Trials per scenario and configuration.
    pub trials: usize,
    /// Frames per trial.
    pub steps: usize,
    /// Worker threads.
    pub threads: usize,
    /// Particle count; `None`: each scene's suggestion (1000 da Vinci, 200 Baxter, as in the paper).
    pub particles: Option<usize>,
    /// Scenarios to run.
    pub scenarios: Vec<Scenario>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            trials: 50,
            steps: crate::sim::STEPS,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            particles: None,
            scenarios: Scenario::ALL.to_vec(),
        }
    }
}

/// A parameter's name and unit (angles in degrees, lengths in mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// E.g. `joint 5` or `base x`.
    pub name: String,
    /// `deg` or `mm`.
    pub unit: &'static str,
}

/// One trial of one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Index into [`CONFIGS`].
    pub config: usize,
    /// End-effector position error per frame (mm).
    pub position_mm: Vec<f64>,
    /// End-effector orientation error per frame (deg).
    pub orientation_deg: Vec<f64>,
    /// Converged |tracked - true| correction of each observable reading
    /// (n_b+1.., jaw last), deg or mm.
    pub observable: Vec<f64>,
    /// All Unknowns only: converged tracked - true of each
    /// non-identifiable parameter (base error rotation and translation,
    /// joints 1..n_b, camera-arm joints), deg or mm.
    pub hidden: Vec<f64>,
}

impl Trial {
    /// Converged position and orientation errors (mm, deg).
    pub fn converged(&self) -> (f64, f64) {
        let w = converged_frames(self.position_mm.len());
        (mean(&self.position_mm[w.clone()]), mean(&self.orientation_deg[w]))
    }
}

/// All trials of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    /// Which.
    pub scenario: Scenario,
    /// n_b of the scene.
    pub n_b: usize,
    /// The observable readings' names and units.
    pub observable: Vec<Param>,
    /// The non-identifiable parameters' names and units (All Unknowns).
    pub hidden: Vec<Param>,
    /// `trials[config][trial]`.
    pub trials: Vec<Vec<Trial>>,
}

/// Mean of a slice (NaN when empty).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Reading `i` of a sequence's robot: its name and whether it is prismatic.
fn reading_param(seq: &Sequence, i: usize) -> Param {
    let joints = &seq.header.robot.joints;
    match joints.get(i) {
        Some(j) => Param { name: format!("joint {}", i + 1), unit: if j.kind == "prismatic" { "mm" } else { "deg" } },
        None => Param { name: "jaw".into(), unit: "deg" },
    }
}

fn scale(p: &Param) -> f64 {
    if p.unit == "mm" {
        1e3
    } else {
        180.0 / std::f64::consts::PI
    }
}

/// The true calibration error T^{b-}_b of a frame: the calibrated
/// camera-from-base at the true camera-arm joints, against the true one.
fn true_base_error(seq: &Sequence, scene: &Scene<f64, DhChain<f64>>, frame: usize) -> Option<Pose<f64>> {
    let f = &seq.frames[frame];
    let t = f.truth.as_ref()?;
    let q = t.joints.as_ref()?;
    let cam_from_ee = pose_of_rows(t.camera_from_end_effector.as_ref()?)?;
    let cam_from_base = cam_from_ee * scene.robot.end_effector_pose(0, q).inverse();
    let qc = t.camera_joints.clone().unwrap_or_default();
    Some(scene.mount.camera_from_base(&qc).inverse() * cam_from_base)
}

/// Parameter lists of a scene: observable readings, then the
/// non-identifiable parameters All Unknowns tracks.
fn params(seq: &Sequence) -> (Vec<Param>, Vec<Param>) {
    let n = seq.header.robot.reading_count();
    let n_b = seq.header.n_b;
    let observable = (n_b..n).map(|i| reading_param(seq, i)).collect();
    let mut hidden: Vec<Param> = ["x", "y", "z"]
        .iter()
        .map(|a| Param { name: format!("base rot {a}"), unit: "deg" })
        .chain(["x", "y", "z"].iter().map(|a| Param { name: format!("base {a}"), unit: "mm" }))
        .collect();
    hidden.extend((0..n_b).map(|i| reading_param(seq, i)));
    if let Some(arm) = &seq.header.camera_arm {
        for (i, j) in arm.robot.joints.iter().enumerate() {
            hidden.push(Param { name: format!("camera joint {}", i + 1), unit: if j.kind == "prismatic" { "mm" } else { "deg" } });
        }
    }
    (observable, hidden)
}

/// What a configuration reports per frame.
struct Tracked {
    /// End-effector poses.
    poses: Vec<Pose<f64>>,
    /// Tracked corrections of every reading (tool, then camera arm); 0 when untracked.
    corrections: Vec<Vec<f64>>,
    /// The Lumped Error (under All Unknowns, the base error).
    lumped: Vec<[f64; 6]>,
}

/// Runs one configuration on one simulated sequence.
pub fn run_trial(seq: &Sequence, config: usize, seed: u64, particles: Option<usize>) -> Result<Trial, ReplayError> {
    let truth = crate::evaluate::truth_poses(seq).ok_or_else(|| {
        ReplayError::Format(crate::format::FormatError {
            line: 0,
            field: "truth".into(),
            message: "the reproduction needs ground truth in every frame".into(),
        })
    })?;
    let (obs_params, hidden_params) = params(seq);
    let n_b = seq.header.n_b;
    let n = seq.header.robot.reading_count();
    let mode = CONFIGS[config].1;
    // Per frame: poses, and the tracked corrections of every reading (tool, then camera arm).
    let Tracked { poses, corrections: tracked, lumped } = match mode {
        None => {
            let p = crate::evaluate::calibration_only(seq)?;
            let k = p.len();
            Tracked { poses: p, corrections: vec![vec![0.0; n]; k], lumped: vec![[0.0; 6]; k] }
        }
        Some(mode) => {
            let out = replay(seq, Options { mode, particles, seed, single_precision: false, threads: 1 })?;
            // The first reading the mode tracks; its errors follow in order.
            let first = match mode {
                Mode::Lumped => n,
                Mode::LumpedJoints => n_b,
                Mode::AllUnknowns => 0,
            };
            let tracked = out
                .estimates
                .iter()
                .map(|e| {
                    let mut v = vec![0.0; n + seq.frames[0].camera_joints.len()];
                    for (k, x) in e.joint_errors.iter().enumerate() {
                        if let Some(slot) = v.get_mut(first + k) {
                            *slot = *x;
                        }
                    }
                    v
                })
                .collect();
            let lumped = out.estimates.iter().map(|e| e.lumped).collect();
            Tracked { poses: replay_poses(&out), corrections: tracked, lumped }
        }
    };
    let (mut position_mm, mut orientation_deg) = (Vec::new(), Vec::new());
    for (t, e) in truth.iter().zip(&poses) {
        let (dt, dr) = pose_error(t, e);
        position_mm.push(dt * 1e3);
        orientation_deg.push(dr.to_degrees());
    }
    let window = converged_frames(seq.frames.len());
    let true_correction = |f: usize, i: usize| -> f64 {
        let fr = &seq.frames[f];
        let t = fr.truth.as_ref().expect("checked above");
        if i < n {
            t.joints.as_ref().map_or(0.0, |q| q[i] - fr.joints[i])
        } else {
            t.camera_joints.as_ref().map_or(0.0, |q| q[i - n] - fr.camera_joints[i - n])
        }
    };
    let observable = (n_b..n)
        .zip(&obs_params)
        .map(|(i, p)| mean(&window.clone().map(|f| (tracked[f][i] - true_correction(f, i)).abs()).collect::<Vec<_>>()) * scale(p))
        .collect();
    let hidden = if mode == Some(Mode::AllUnknowns) {
        let scene = seq.scene::<f64>()?;
        let mut h = vec![0.0; hidden_params.len()];
        for f in window.clone() {
            let truth_base = true_base_error(seq, &scene, f).unwrap_or_else(Pose::identity);
            // The tracked base error against the truth, in the calibrated base frame.
            let d = pose_from_vector(&lumped[f]) * truth_base.inverse();
            let w = d.rotation.scaled_axis();
            let b = pose_from_vector(&lumped[f]).translation.vector - truth_base.translation.vector;
            for k in 0..3 {
                h[k] += w[k].to_degrees();
                h[3 + k] += b[k] * 1e3;
            }
            let cams = seq.frames[f].camera_joints.len();
            for (j, i) in (0..n_b).chain(n..n + cams).enumerate() {
                h[6 + j] += (tracked[f][i] - true_correction(f, i)) * scale(&hidden_params[6 + j]);
            }
        }
        h.iter().map(|x| x / window.len() as f64).collect()
    } else {
        Vec::new()
    };
    Ok(Trial { config, position_mm, orientation_deg, observable, hidden })
}

/// Runs every scenario's trials on `settings.threads` workers.
pub fn run(settings: &Settings) -> Result<Vec<ScenarioResult>, ReplayError> {
    run_with_progress(settings, &|_, _| {})
}

/// [`run`], calling `progress(done, total)` (filter runs) before the first
/// run and after each, from the worker threads (the CLI's progress bar).
pub fn run_with_progress(settings: &Settings, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Vec<ScenarioResult>, ReplayError> {
    let jobs: Vec<(usize, usize)> =
        (0..settings.scenarios.len()).flat_map(|s| (0..settings.trials).map(move |t| (s, t))).collect();
    let total = jobs.len() * CONFIGS.len();
    let done = AtomicUsize::new(0);
    let report = |d: usize| progress(d, total);
    report(0);
    let results = in_parallel(jobs.len(), settings.threads, &|i| {
        let (si, trial) = jobs[i];
        let seq = settings.scenarios[si].simulate(trial as u64 + 1, settings.steps);
        let mut out = Vec::new();
        let mut err = None;
        for c in 0..CONFIGS.len() {
            match run_trial(&seq, c, trial as u64, settings.particles) {
                Ok(t) => out.push(t),
                Err(e) => err = Some(e),
            }
            report(done.fetch_add(1, Ordering::Relaxed) + 1);
        }
        match err {
            Some(e) => Err(e),
            None => Ok(out),
        }
    });
    let mut out: Vec<ScenarioResult> = settings
        .scenarios
        .iter()
        .map(|s| {
            let seq = s.simulate(1, 1);
            let (observable, hidden) = params(&seq);
            ScenarioResult { scenario: *s, n_b: seq.header.n_b, observable, hidden, trials: vec![Vec::new(); CONFIGS.len()] }
        })
        .collect();
    for (job, r) in results.into_iter().enumerate() {
        for t in r? {
            out[jobs[job].0].trials[t.config].push(t);
        }
    }
    Ok(out)
}

/// `work(0..jobs)` on `threads` workers (each takes the next job as it
/// finishes one); the results in job order, whatever the threads' timing.
pub fn in_parallel<R: Send>(jobs: usize, threads: usize, work: &(dyn Fn(usize) -> R + Sync)) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= jobs {
                    break;
                }
                let r = work(i);
                results.lock().expect("no worker panics while holding the lock").push((i, r));
            });
        }
    });
    let mut results = results.into_inner().expect("workers finished");
    results.sort_by_key(|(job, _)| *job);
    results.into_iter().map(|(_, r)| r).collect()
}

/// Median and quartiles of a list, as `median [q1, q3]`.
pub fn summary(v: &[f64]) -> String {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(|a, b| a.total_cmp(b));
    let q = |p| crate::plot::quantile(&s, p);
    format!("{:.2} [{:.2}, {:.2}]", q(0.5), q(0.25), q(0.75))
}

/// The tables, as Markdown.
pub fn tables(results: &[ScenarioResult]) -> String {
    let mut s = String::new();
    for r in results {
        let trials = r.trials[0].len();
        s.push_str(&format!(
            "\n### {} (n_b = {}, {trials} trials; median [quartiles] over trials of the mean error over the last 40 frames)\n\n",
            r.scenario.title(),
            r.n_b
        ));
        s.push_str("| configuration | position error (mm) | orientation error (deg) |");
        for p in &r.observable {
            s.push_str(&format!(" {} error ({}) |", p.name, p.unit));
        }
        s.push_str("\n|---|---|---|");
        s.push_str(&"---|".repeat(r.observable.len()));
        s.push('\n');
        for (c, (name, _)) in CONFIGS.iter().enumerate() {
            let (p, o): (Vec<f64>, Vec<f64>) = r.trials[c].iter().map(Trial::converged).unzip();
            s.push_str(&format!("| {name} | {} | {} |", summary(&p), summary(&o)));
            for k in 0..r.observable.len() {
                let v: Vec<f64> = r.trials[c].iter().map(|t| t.observable[k]).collect();
                s.push_str(&format!(" {} |", summary(&v)));
            }
            s.push('\n');
        }
        let au = &r.trials[1];
        s.push_str(&format!(
            "\nAll Unknowns, the non-identifiable parameters (tracked - true, converged, over {trials} trials):\n\n| parameter | median | 5th percentile | 95th percentile | largest magnitude |\n|---|---|---|---|---|\n"
        ));
        for (k, p) in r.hidden.iter().enumerate() {
            let mut v: Vec<f64> = au.iter().map(|t| t.hidden[k]).collect();
            v.sort_by(|a, b| a.total_cmp(b));
            let q = |x| crate::plot::quantile(&v, x);
            let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            s.push_str(&format!("| {} ({}) | {:.2} | {:.2} | {:.2} | {:.2} |\n", p.name, p.unit, q(0.5), q(0.05), q(0.95), big));
        }
    }
    s
}

/// Writes the figures, `results.md` (the tables) and `trials.csv` into
/// `dir`; returns the paths written.
pub fn write_outputs(results: &[ScenarioResult], dir: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    use crate::plot::{figure, Panel};
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let mut write = |name: String, text: String| -> std::io::Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, text)?;
        written.push(p);
        Ok(())
    };
    // The filter configurations (calibration only sits far above them; it
    // is in the tables).
    let filters = 1..CONFIGS.len();
    let short = |c: usize| ["calibration", "AU", "LE", "LE+J"][c].to_string();
    for r in results {
        let name = r.scenario.name();
        let n_trials = r.trials[0].len();
        let over_time = |f: fn(&Trial) -> &Vec<f64>| -> Vec<(String, usize, Vec<[f64; 2]>)> {
            filters
                .clone()
                .map(|c| {
                    let frames = r.trials[c].first().map_or(0, |t| f(t).len());
                    let pts = (0..frames).map(|k| [k as f64, mean(&r.trials[c].iter().map(|t| f(t)[k]).collect::<Vec<_>>())]).collect();
                    (CONFIGS[c].0.to_string(), c, pts)
                })
                .collect()
        };
        write(
            format!("{name}_error_over_time.svg"),
            figure(&[
                Panel::Lines {
                    title: format!("{}: mean position error ({n_trials} trials)", r.scenario.title()),
                    x_label: "frame".into(),
                    y_label: "end-effector position error (mm)".into(),
                    series: over_time(|t| &t.position_mm),
                },
                Panel::Lines {
                    title: "mean orientation error".into(),
                    x_label: "frame".into(),
                    y_label: "end-effector orientation error (deg)".into(),
                    series: over_time(|t| &t.orientation_deg),
                },
            ]),
        )?;
        let conv = |k: usize| -> Vec<(String, usize, Vec<f64>)> {
            filters
                .clone()
                .map(|c| {
                    let v = r.trials[c].iter().map(|t| if k == 0 { t.converged().0 } else { t.converged().1 }).collect();
                    (short(c), c, v)
                })
                .collect()
        };
        write(
            format!("{name}_converged.svg"),
            figure(&[
                Panel::Boxes { title: format!("{}: converged", r.scenario.title()), y_label: "position error (mm)".into(), groups: conv(0) },
                Panel::Boxes { title: "converged".into(), y_label: "orientation error (deg)".into(), groups: conv(1) },
            ]),
        )?;
        let joints: Vec<Panel> = r
            .observable
            .iter()
            .enumerate()
            .map(|(k, p)| Panel::Boxes {
                title: format!("{} error", p.name),
                y_label: format!("|tracked - true| ({})", p.unit),
                groups: filters.clone().map(|c| (short(c), c, r.trials[c].iter().map(|t| t.observable[k]).collect())).collect(),
            })
            .collect();
        write(format!("{name}_observable_joints.svg"), figure(&joints))?;
        let au = &r.trials[1];
        let group = |pred: &dyn Fn(&Param) -> bool| -> Vec<(String, usize, Vec<f64>)> {
            r.hidden
                .iter()
                .enumerate()
                .filter(|(_, p)| pred(p))
                .map(|(k, p)| (p.name.replace("base ", "").replace("camera joint", "cam").replace("joint ", "q"), k, au.iter().map(|t| t.hidden[k]).collect()))
                .collect()
        };
        write(
            format!("{name}_all_unknowns.svg"),
            figure(&[
                Panel::Boxes {
                    title: "All Unknowns: base error, rotation".into(),
                    y_label: "tracked - true (deg)".into(),
                    groups: group(&|p| p.name.starts_with("base rot")),
                },
                Panel::Boxes {
                    title: "base error, translation".into(),
                    y_label: "tracked - true (mm)".into(),
                    groups: group(&|p| p.name.starts_with("base") && !p.name.starts_with("base rot")),
                },
                Panel::Boxes {
                    title: "hidden joints".into(),
                    y_label: "tracked - true (deg; mm if prismatic)".into(),
                    groups: group(&|p| !p.name.starts_with("base")),
                },
            ]),
        )?;
    }
    write("results.md".into(), tables(results))?;
    let mut csv = String::from("scenario,trial,configuration,position_mm,orientation_deg\n");
    for r in results {
        for (c, trials) in r.trials.iter().enumerate() {
            for (k, t) in trials.iter().enumerate() {
                let (p, o) = t.converged();
                csv.push_str(&format!("{},{},{},{p:.4},{o:.4}\n", r.scenario.name(), k + 1, CONFIGS[c].0));
            }
        }
    }
    write("trials.csv".into(), csv)?;
    Ok(written)
}

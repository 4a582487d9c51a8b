//! The two-PSM scenes in the reproduction (`lumped reproduce`; beyond the
//! paper, issue 16): trials of two instruments under one endoscope
//! (`sim::two_psm`, stationary and on the ECM), each tool under calibration
//! only and the three filter configurations with the unlabelled detections
//! routed between the tools (`lumped::multi`), with the metric of the
//! single-tool scenes ([`reproduce`](crate::reproduce): per tool, the mean
//! of its per-frame errors over the last 40 frames).

use crate::evaluate::{calibration_only, pose_error, pose_of_rows};
use crate::multi::MultiSequence;
use crate::multi_replay::{replay_multi, tool_sequence, tool_truths, Together};
use crate::replay::{Options, ReplayError};
use crate::reproduce::{converged_frames, in_parallel, mean, Settings, CONFIGS};
use lumped::Pose;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One two-PSM scene's trials.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolsResult {
    /// The endoscope on the ECM (else stationary).
    pub eye_in_hand: bool,
    /// The tools' names.
    pub tools: Vec<String>,
    /// Per [`CONFIGS`] entry, per tool, per trial: converged position and
    /// orientation errors (mm, deg).
    pub converged: Vec<Vec<Vec<(f64, f64)>>>,
}

impl ToolsResult {
    /// The scene's name in file names (`lumped simulate --scenario`'s).
    pub fn name(&self) -> &'static str {
        if self.eye_in_hand {
            "two-psm-eye-in-hand"
        } else {
            "two-psm"
        }
    }

    /// A title for tables and plots.
    pub fn title(&self) -> &'static str {
        if self.eye_in_hand {
            "Two PSMs, endoscope on the ECM"
        } else {
            "Two PSMs, stationary endoscope"
        }
    }
}

/// One trial's errors: per [`CONFIGS`] entry, per tool, converged position
/// and orientation (mm, deg).
type TrialErrors = Vec<Vec<(f64, f64)>>;

/// Each tool's converged errors (mm, deg) in `poses[k]` against its truth.
fn converged(truths: &[Option<Vec<Pose<f64>>>], poses: &[Vec<Pose<f64>>], steps: usize) -> Vec<(f64, f64)> {
    let window = converged_frames(steps);
    truths
        .iter()
        .zip(poses)
        .map(|(truth, est)| {
            let (mm, deg): (Vec<f64>, Vec<f64>) =
                window.clone().filter_map(|f| Some(pose_error(truth.as_ref()?.get(f)?, est.get(f)?))).map(|(t, r)| (t * 1e3, r.to_degrees())).unzip();
            (mean(&mm), mean(&deg))
        })
        .collect()
}

/// One trial: every configuration on one simulated scene; per
/// configuration, per tool, its converged errors.
fn trial(seq: &MultiSequence, seed: u64, particles: Option<usize>) -> Result<TrialErrors, ReplayError> {
    let truths = tool_truths(seq);
    let steps = seq.frames.len();
    let mut out = Vec::new();
    for (_, mode) in CONFIGS {
        let poses: Vec<Vec<Pose<f64>>> = match mode {
            None => (0..seq.header.tools.len()).map(|k| tool_sequence(seq, k).map_or(Ok(Vec::new()), |v| calibration_only(&v))).collect::<Result<_, _>>()?,
            Some(mode) => {
                let r = replay_multi(seq, Options { mode, particles, seed, single_precision: false, threads: 1 }, Together::ROUTED)?;
                let nan = || Pose::translation(f64::NAN, f64::NAN, f64::NAN);
                (0..seq.header.tools.len())
                    .map(|k| r.lines.iter().map(|l| l.tools.get(k).and_then(|e| pose_of_rows(&e.camera_from_end_effector)).unwrap_or_else(nan)).collect())
                    .collect()
            }
        };
        out.push(converged(&truths, &poses, steps));
    }
    Ok(out)
}

/// Runs `settings.trials` trials of each scene of `scenes` (true: on the
/// ECM) on `settings.threads` workers, `progress(done, total)` after each
/// trial; trial t simulates seed t + 1 and replays with seed t, as the
/// single-tool scenes do.
pub fn run(settings: &Settings, scenes: &[bool], progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Vec<ToolsResult>, ReplayError> {
    let jobs: Vec<(usize, usize)> = (0..scenes.len()).flat_map(|s| (0..settings.trials).map(move |t| (s, t))).collect();
    let done = AtomicUsize::new(0);
    progress(0, jobs.len());
    let results = in_parallel(jobs.len(), settings.threads, &|i| {
        let (si, t) = jobs[i];
        let seq = crate::sim::two_psm::simulate(&crate::sim::dvrk::Params::paper(), scenes[si], t as u64 + 1, settings.steps);
        let r = trial(&seq, t as u64, settings.particles);
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
        r
    });
    let mut out: Vec<ToolsResult> = scenes
        .iter()
        .map(|&eye_in_hand| {
            let seq = crate::sim::two_psm::simulate(&crate::sim::dvrk::Params::paper(), eye_in_hand, 1, 1);
            let tools: Vec<String> = (0..seq.header.tools.len()).map(|k| seq.header.tool_name(k)).collect();
            let converged = vec![vec![Vec::new(); tools.len()]; CONFIGS.len()];
            ToolsResult { eye_in_hand, tools, converged }
        })
        .collect();
    for (job, r) in results.into_iter().enumerate() {
        for (c, per_tool) in r?.into_iter().enumerate() {
            for (k, e) in per_tool.into_iter().enumerate() {
                out[jobs[job].0].converged[c][k].push(e);
            }
        }
    }
    Ok(out)
}

/// The tables, as Markdown: per scene, per configuration and tool, the
/// converged errors' median and quartiles (`median [q1, q3]`).
pub fn tables(results: &[ToolsResult]) -> String {
    let mut t = String::new();
    for r in results {
        let trials = r.converged.first().and_then(|c| c.first()).map_or(0, Vec::len);
        t += &format!("\n### {} ({trials} trials, the unlabelled detections routed by the tools' estimates)\n\n", r.title());
        t += "| configuration | tool | position (mm) | orientation (deg) |\n|---|---|---|---|\n";
        for (c, per_tool) in r.converged.iter().enumerate() {
            for (name, v) in r.tools.iter().zip(per_tool) {
                let (p, o): (Vec<f64>, Vec<f64>) = v.iter().copied().unzip();
                t += &format!("| {} | {name} | {} | {} |\n", CONFIGS[c].0, crate::reproduce::summary(&p), crate::reproduce::summary(&o));
            }
        }
    }
    t
}

/// Writes each scene's box plots of the converged errors (`<scene>_converged.svg`)
/// and `two_psm_trials.csv` into `dir`; returns the paths written.
pub fn write_outputs(results: &[ToolsResult], dir: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    use crate::plot::{figure, Panel};
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let short = ["calibration", "AU", "LE", "LE+J"];
    for r in results {
        // The filters (calibration only, far above, is in the tables); a
        // group per configuration and tool.
        let groups = |pick: fn(&(f64, f64)) -> f64| -> Vec<(String, usize, Vec<f64>)> {
            (1..CONFIGS.len())
                .flat_map(|c| r.tools.iter().enumerate().map(move |(k, name)| (c, k, name)))
                .map(|(c, k, name)| (format!("{} {name}", short[c]), c, r.converged[c][k].iter().map(pick).collect()))
                .collect()
        };
        let p = dir.join(format!("{}_converged.svg", r.name()));
        std::fs::write(
            &p,
            figure(&[
                Panel::Boxes { title: format!("{}: converged", r.title()), y_label: "position error (mm)".into(), groups: groups(|e| e.0) },
                Panel::Boxes { title: "converged".into(), y_label: "orientation error (deg)".into(), groups: groups(|e| e.1) },
            ]),
        )?;
        written.push(p);
    }
    let mut csv = String::from("scenario,trial,configuration,tool,position_mm,orientation_deg\n");
    for r in results {
        for (c, per_tool) in r.converged.iter().enumerate() {
            for (name, v) in r.tools.iter().zip(per_tool) {
                for (t, (p, o)) in v.iter().enumerate() {
                    csv += &format!("{},{},{},{name},{p:.4},{o:.4}\n", r.name(), t + 1, CONFIGS[c].0);
                }
            }
        }
    }
    let p = dir.join("two_psm_trials.csv");
    std::fs::write(&p, csv)?;
    written.push(p);
    Ok(written)
}

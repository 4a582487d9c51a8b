//! `lumped`: the command-line program: replay, evaluate, simulate, reproduce,
//! bench, dvrk. Arguments are parsed with clap (per-command `--help`,
//! `--version`, errors that name the bad value, `lumped completions SHELL`).
//! `replay`'s arguments and output are a contract (docs/FORMATS.md).

use clap::{Args, CommandFactory, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use lumped::Mode;
use lumped_tools::format::{Sequence, SequenceReader};
use lumped_tools::replay::{replay_stream_with_robot, Options, ReplayError, MAX_PARTICLES};
use lumped_tools::sim::Scenario;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Tool tracking under a partially visible kinematic chain: the Lumped Error
/// particle filter (Richter, Lu, Orosco, Yip, IEEE T-RO 2021).
#[derive(Parser)]
#[command(name = "lumped", version, propagate_version = true, max_term_width = 100)]
struct Cli {
    /// Nothing on standard error but errors: no progress bar, notes or warnings.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reads a FORMATS.md sequence and writes one estimate per frame (JSON Lines) to standard output.
    Replay(ReplayArgs),
    /// Compares calibration only and the paper's configurations on sequences with ground truth.
    Evaluate(EvaluateArgs),
    /// Writes one simulated trial of the paper's experiments as a FORMATS.md sequence with ground truth.
    Simulate(SimulateArgs),
    /// The paper's evaluation: trials of every scenario under every configuration; tables and plots.
    Reproduce(ReproduceArgs),
    /// Time per frame and per particle, threads, and the limit ratio against one core's vector peak.
    Bench(BenchArgs),
    /// Loads a dVRK arm configuration (share/arm/*.json) and prints the chain it describes.
    Dvrk(DvrkArgs),
    /// Prints a shell completion script (e.g. `lumped completions bash > /etc/bash_completion.d/lumped`).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

/// The paper's three configurations.
#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    /// Lumped Error only (n_b hidden joints and the calibration in one transform).
    Lumped,
    /// Lumped Error + Observable Joints.
    LumpedJoints,
    /// All Unknowns: base-to-camera error and every joint's error.
    AllUnknowns,
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Lumped => Mode::Lumped,
            ModeArg::LumpedJoints => Mode::LumpedJoints,
            ModeArg::AllUnknowns => Mode::AllUnknowns,
        }
    }
}

/// A scenario name of the simulator.
fn scenario(s: &str) -> Result<Scenario, String> {
    let names: Vec<&str> = Scenario::ALL.iter().map(|s| s.name()).collect();
    Scenario::parse(s).ok_or(format!("unknown scenario (one of {})", names.join(", ")))
}

/// What `lumped simulate` writes: one of the paper's scenarios, or the
/// two-PSM scene (version 2).
#[derive(Clone, Copy)]
enum SimScene {
    Single(Scenario),
    TwoPsm { eye_in_hand: bool },
}

fn sim_scene(s: &str) -> Result<SimScene, String> {
    match s {
        "two-psm" => Ok(SimScene::TwoPsm { eye_in_hand: false }),
        "two-psm-eye-in-hand" => Ok(SimScene::TwoPsm { eye_in_hand: true }),
        s => scenario(s).map(SimScene::Single).map_err(|e| e.replace(")", ", two-psm, two-psm-eye-in-hand)")),
    }
}

fn threads(s: &str) -> Result<usize, String> {
    let max = lumped::filter::MAX_THREADS;
    s.parse().ok().filter(|t| (1..=max).contains(t)).ok_or(format!("a whole number from 1 to {max}"))
}

fn particles(s: &str) -> Result<usize, String> {
    s.parse().ok().filter(|n| (1..=MAX_PARTICLES).contains(n)).ok_or(format!("a whole number from 1 to {MAX_PARTICLES}"))
}

fn up_to(s: &str, max: usize) -> Result<usize, String> {
    s.parse().ok().filter(|n| (1..=max).contains(n)).ok_or(format!("a whole number from 1 to {max}"))
}

/// Frames of a sequence held in memory (`reproduce`).
fn steps(s: &str) -> Result<usize, String> {
    up_to(s, lumped_tools::sim::MAX_STEPS)
}

/// Frames of a streamed sequence (`simulate`).
fn stream_steps(s: &str) -> Result<usize, String> {
    up_to(s, lumped_tools::sim::MAX_STREAM_STEPS)
}

fn positive(s: &str) -> Result<usize, String> {
    s.parse().ok().filter(|&n: &usize| n > 0).ok_or("a positive whole number".to_string())
}

#[derive(Args)]
struct ReplayArgs {
    /// The sequence file (FORMATS.md JSON Lines).
    sequence: PathBuf,
    /// The configuration.
    #[arg(long, value_enum, default_value = "lumped")]
    mode: ModeArg,
    /// Particle count (default: the header's suggestion, else 1000).
    #[arg(long, value_parser = particles)]
    particles: Option<usize>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Compute in f32 instead of f64.
    #[arg(long = "f32")]
    single_precision: bool,
    /// Threads per step (the estimates do not depend on it).
    #[arg(long, default_value = "1", value_parser = threads)]
    threads: usize,
    /// The tool's kinematics (and joint limits) from a dVRK arm
    /// configuration file (share/arm/*.json) instead of the header's robot;
    /// the header's features, cameras and settings stay.
    #[arg(long, value_name = "ARM_CONFIG")]
    dvrk_arm: Option<PathBuf>,
    /// With --dvrk-arm: the tool, NAME:MODEL[version], instead of the file's `tool`.
    #[arg(long, requires = "dvrk_arm")]
    dvrk_tool: Option<String>,
    /// With --dvrk-arm: the share folder (default: the configuration's folder's parent).
    #[arg(long, requires = "dvrk_arm")]
    dvrk_share: Option<PathBuf>,
    /// Version 2 sequences (several tools): give every unlabelled detection
    /// to every tool's filter instead of routing them by the tools'
    /// estimates (each tool tracked as if alone).
    #[arg(long)]
    no_route: bool,
    /// Version 2 sequences, camera on an arm: after each frame, weigh each
    /// tool's filter by what the other tools saw of the camera's shake (the
    /// arm's reading noise). The shake is tracked better; the tools' poses,
    /// measured, are not (docs/results.md).
    #[arg(long)]
    share_shake: bool,
}

#[derive(Args)]
struct EvaluateArgs {
    /// Sequences with ground truth (default: the sample sequences in $LUMPED_DATA or the repository's data/).
    sequences: Vec<PathBuf>,
    /// Seeds 0..K per configuration.
    #[arg(long, default_value = "3", value_parser = positive)]
    seeds: usize,
    /// Particle count (default: each header's suggestion).
    #[arg(long, value_parser = particles)]
    particles: Option<usize>,
    /// Only these configurations (repeatable).
    #[arg(long, value_enum)]
    mode: Vec<ModeArg>,
    /// Repeat with the header's gains (gammas) and walk deviations each halved and doubled.
    #[arg(long)]
    sensitivity: bool,
    /// One JSON object per sequence (JSON Lines) instead of Markdown tables.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SimulateArgs {
    /// The scene (stationary, eye-in-hand, baxter, baxter-paper-sum; two-psm and
    /// two-psm-eye-in-hand write version 2 sequences with two tools).
    #[arg(long, default_value = "stationary", value_parser = sim_scene)]
    scenario: SimScene,
    /// Trial seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Frames (written as they are made: memory does not grow with them).
    #[arg(long, default_value_t = lumped_tools::sim::STEPS, value_parser = stream_steps)]
    steps: usize,
    /// Output file (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct ReproduceArgs {
    /// Output folder for the tables, plots, results.md and trials.csv.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Trials per scenario and configuration.
    #[arg(long, default_value = "50", value_parser = positive)]
    trials: usize,
    /// Worker threads (default: one per core).
    #[arg(long, value_parser = positive)]
    threads: Option<usize>,
    /// Particle count (default: each scene's, as in the paper: 1000 da Vinci, 200 Baxter).
    #[arg(long, value_parser = particles)]
    particles: Option<usize>,
    /// Frames per trial.
    #[arg(long, default_value_t = lumped_tools::sim::STEPS, value_parser = steps)]
    steps: usize,
    /// Only these scenarios (stationary, eye-in-hand, baxter, baxter-paper-sum, two-psm, two-psm-eye-in-hand; repeatable).
    #[arg(long, value_parser = sim_scene)]
    scenario: Vec<SimScene>,
}

#[derive(Args)]
struct BenchArgs {
    /// Fewer particle counts and frames.
    #[arg(long)]
    quick: bool,
    /// Flop counts per particle from a `flops` build (scripts/bench.sh), for the limit ratio.
    #[arg(long, value_name = "FILE")]
    flops: Option<PathBuf>,
    /// Count the flops per particle and write them to FILE (needs feature `flops`).
    #[arg(long, value_name = "FILE")]
    count_flops: Option<PathBuf>,
}

#[derive(Args)]
struct DvrkArgs {
    /// The arm configuration file (share/arm/*.json).
    arm_config: PathBuf,
    /// The share folder (default: the configuration's folder's parent).
    #[arg(long)]
    share: Option<PathBuf>,
    /// The tool, NAME:MODEL[version], instead of the file's `tool`.
    #[arg(long)]
    tool: Option<String>,
    /// The chain as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Where the sample data is: $LUMPED_DATA, else the repository's `data/`.
fn data_dir() -> PathBuf {
    std::env::var("LUMPED_DATA").map(PathBuf::from).unwrap_or_else(|_| {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
        d.canonicalize().unwrap_or(d)
    })
}

fn default_sequences() -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(data_dir().join("sequences"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "jsonl")).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// A progress bar on standard error with rate and time left; hidden with
/// `--quiet` and when standard error is not a terminal (indicatif's rule).
fn progress_bar(quiet: bool, total: usize, unit: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total as u64);
    // `wide_msg` takes the rest of the line and is cut to it: no wrapping.
    let template = format!("[{{bar:24}}] {{pos}}/{{len}} {unit}, {{per_sec}}, {{eta}} left {{wide_msg}}");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("#>."));
    }
    bar
}

/// `lumped replay`: the file is read twice as a stream (memory for one line
/// and the tracker, whatever its length): once to check every line, so that
/// a bad file writes no estimates, then to track.
fn cmd_replay(a: ReplayArgs, quiet: bool) -> Result<(), String> {
    let path = a.sequence.display().to_string();
    let opts = Options { mode: a.mode.into(), particles: a.particles, seed: a.seed, single_precision: a.single_precision, threads: a.threads };
    if lumped_tools::multi::version_of(&a.sequence).map_err(|e| format!("{path}: {e}"))? == 2 {
        return cmd_replay_multi(&a, opts, quiet);
    }
    let robot = match &a.dvrk_arm {
        None => None,
        Some(arm) => Some(load_dvrk(arm, a.dvrk_share.clone(), a.dvrk_tool.as_deref(), quiet)?.chain),
    };
    let open = || SequenceReader::open(&a.sequence).map_err(|e| format!("{path}: {e}"));
    for frame in open()? {
        frame.map_err(|e| format!("{path}: {e}"))?;
    }
    let reader = open()?;
    let header = reader.header().clone();
    // Lines, for the notes on refused frames (blank lines count).
    let lines = std::cell::RefCell::new(Vec::new());
    let mut frames = reader.map(|r| {
        r.map(|(line, f)| {
            lines.borrow_mut().push(line);
            f
        })
    });
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    let result = replay_stream_with_robot(&header, robot.as_ref(), &mut frames, opts, &mut |r| {
        if let (Some(e), false) = (r.refused, quiet) {
            let line = lines.borrow().get(r.index).copied().unwrap_or(r.index + 2);
            eprintln!("{path}: line {line}: frame refused: {e}; estimate carried over");
        }
        writeln!(w, "{}", serde_json::to_string(&r.estimate).map_err(std::io::Error::other)?)
    });
    match result.map_err(|e| match e {
        ReplayError::Output(e) => e,
        e => std::io::Error::other(format!("{path}: {e}")),
    }).and_then(|()| w.flush())
    {
        // A reader that stops early (`| head`) is not an error.
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.to_string()),
        _ => Ok(()),
    }
}

/// `lumped replay` of a version 2 sequence: one line per frame with every
/// tool's estimate.
fn cmd_replay_multi(a: &ReplayArgs, opts: Options, quiet: bool) -> Result<(), String> {
    use lumped_tools::multi_replay::{replay_multi, Together};
    let path = a.sequence.display().to_string();
    if a.dvrk_arm.is_some() {
        return Err(format!("{path}: --dvrk-arm takes a version 1 sequence (one tool)"));
    }
    let seq = lumped_tools::multi::MultiSequence::load(&a.sequence).map_err(|e| format!("{path}: {e}"))?;
    if a.no_route && a.share_shake {
        return Err(format!("{path}: --share-shake goes with routing (not with --no-route)"));
    }
    let together = Together { route: !a.no_route, share_noise: a.share_shake };
    let out = replay_multi(&seq, opts, together).map_err(|e| format!("{path}: {e}"))?;
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    let mut write = || -> std::io::Result<()> {
        for (i, (line, results)) in out.lines.iter().zip(&out.results).enumerate() {
            for (k, r) in results.iter().enumerate() {
                if let (Some(e), false) = (&r.refused, quiet) {
                    eprintln!("{path}: line {}: tool {k}: frame refused: {e}; estimate carried over", i + 2);
                }
            }
            writeln!(w, "{}", serde_json::to_string(line).map_err(std::io::Error::other)?)?;
        }
        w.flush()
    };
    match write() {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.to_string()),
        _ => Ok(()),
    }
}

fn cmd_evaluate(a: EvaluateArgs, quiet: bool) -> Result<(), String> {
    use lumped_tools::evaluate::{compare_with_progress, with_scaled_settings, CONFIGURATIONS, SENSITIVITY};
    let paths = if a.sequences.is_empty() { default_sequences() } else { a.sequences };
    if paths.is_empty() {
        return Err(format!("no sequences given and none found in {}", data_dir().join("sequences").display()));
    }
    let modes: Vec<Mode> =
        if a.mode.is_empty() { CONFIGURATIONS.iter().map(|(_, m)| *m).collect() } else { a.mode.into_iter().map(Mode::from).collect() };
    let settings: Vec<(&str, f64, f64)> = if a.sensitivity { SENSITIVITY.to_vec() } else { vec![("header", 1.0, 1.0)] };
    let runs = paths.len() * settings.len() * modes.len() * a.seeds;
    let bar = progress_bar(quiet, runs, "replays");
    let print = |s: String| bar.suspend(|| println!("{s}"));
    if a.sensitivity && !a.json {
        print("| sequence | settings | configuration | position median / worst (mm) | orientation median / worst (deg) |\n|---|---|---|---|---|".into());
    }
    for path in paths {
        let name = path.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
        bar.set_message(name.clone());
        if lumped_tools::multi::version_of(&path).map_err(|e| format!("{}: {e}", path.display()))? == 2 {
            // Two replays (routed, alone) per seed and configuration.
            bar.inc_length((modes.len() * a.seeds) as u64);
            evaluate_tools(&path, (a.seeds, a.particles, a.json, a.sensitivity), &modes, &|| bar.inc(1), &print)?;
            continue;
        }
        let seq = Sequence::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        for &(label, gammas, walk) in &settings {
            let scaled = if a.sensitivity { with_scaled_settings(&seq, gammas, walk).map_err(|e| format!("{}: {e}", path.display()))? } else { seq.clone() };
            let rows = compare_with_progress(&scaled, 0..a.seeds as u64, a.particles, &modes, &|| bar.inc(1))
                .map_err(|e| format!("{}: {e}", path.display()))?;
            if a.json {
                let line = serde_json::json!({"sequence": path, "settings": label, "n_b": seq.header.n_b, "rows": rows_json(&rows)});
                print(line.to_string());
            } else if a.sensitivity {
                for r in rows.iter().skip(1) {
                    print(format!("| {name} | {label} | {} | {} |", r.name, r.summary()));
                }
            } else {
                print(rows_table(&format!("{} (n_b = {}, median over frames 100-139; one value per seed)", path.display(), seq.header.n_b), &rows));
            }
        }
    }
    bar.finish_and_clear();
    Ok(())
}

/// `lumped evaluate` of a version 2 sequence: per tool, calibration only and
/// each configuration with routing and alone.
/// `(seeds, particles, json, sensitivity)` are `lumped evaluate`'s options.
fn evaluate_tools(
    path: &std::path::Path,
    (seeds, particles, json, sensitivity): (usize, Option<usize>, bool, bool),
    modes: &[Mode],
    tick: &dyn Fn(),
    print: &dyn Fn(String),
) -> Result<(), String> {
    let seq = lumped_tools::multi::MultiSequence::load(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if sensitivity {
        return Err(format!("{}: --sensitivity takes version 1 sequences", path.display()));
    }
    let tools = lumped_tools::multi_replay::compare_tools(&seq, 0..seeds as u64, particles, modes, tick).map_err(|e| format!("{}: {e}", path.display()))?;
    for tool in tools {
        let shaken: Vec<_> = tool.rows.iter().zip(&tool.shake).filter(|(_, s)| !s.is_empty()).collect();
        if json {
            let mut rows = rows_json(&tool.rows);
            for (row, shake) in rows.iter_mut().zip(&tool.shake).filter(|(_, s)| !s.is_empty()) {
                row["shake_error"] = serde_json::json!(shake);
            }
            print(serde_json::json!({"sequence": path, "tool": tool.name, "rows": rows}).to_string());
        } else {
            let title = format!("{} tool {} (median over frames 100-139; one value per seed; routed: the unlabelled detections routed by the tools' estimates, alone: every detection to every tool; shake shared: each tool weighed by what the others saw of the camera's shake)", path.display(), tool.name);
            print(rows_table(&title, &tool.rows));
            if !shaken.is_empty() {
                let mut t = "\nThe camera's shake as tracked: rms error of the camera readings' noise, in prior deviations (1: a zero estimate)\n\n| configuration | median / worst | per seed |\n|---|---|---|".to_string();
                for (row, shake) in shaken {
                    let (median, worst) = (lumped_tools::evaluate::median(shake.clone()), shake.iter().copied().fold(f64::NAN, f64::max));
                    t += &format!("\n| {} | {median:.2} / {worst:.2} | {} |", row.name, per_seed(shake));
                }
                print(t);
            }
        }
    }
    Ok(())
}

/// Evaluation rows as `lumped evaluate --json` writes them.
fn rows_json(rows: &[lumped_tools::evaluate::Row]) -> Vec<serde_json::Value> {
    rows.iter()
        .map(|r| serde_json::json!({
            "configuration": r.name, "position_mm": r.position_mm, "orientation_deg": r.orientation_deg,
            "step_us": if r.step_us > 0.0 { Some(r.step_us) } else { None },
        }))
        .collect()
}

/// One value per seed, as the evaluation tables print them.
fn per_seed(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(" ")
}

/// Evaluation rows as a Markdown table under `title`.
fn rows_table(title: &str, rows: &[lumped_tools::evaluate::Row]) -> String {
    let mut t = format!("\n{title}\n\n");
    t += "| configuration | position median / worst (mm) | orientation median / worst (deg) | position per seed (mm) | orientation per seed (deg) | time per frame (ms) |\n|---|---|---|---|---|---|";
    for r in rows {
        let ms = if r.step_us > 0.0 { format!("{:.1}", r.step_us / 1e3) } else { "-".into() };
        t += &format!("\n| {} | {} | {} | {} | {} |", r.name, r.summary(), per_seed(&r.position_mm), per_seed(&r.orientation_deg), ms);
    }
    t
}

/// Streams the frames as they are made (memory does not grow with
/// `--steps`); a reader that closes the pipe early (`| head`) ends it
/// quietly.
fn cmd_simulate(a: SimulateArgs) -> Result<(), String> {
    let place = |e: std::io::Error| match &a.out {
        Some(path) => format!("{}: {e}", path.display()),
        None => e.to_string(),
    };
    let out: Box<dyn Write> = match &a.out {
        Some(path) => Box::new(std::fs::File::create(path).map_err(place)?),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut sink = lumped_tools::sim::JsonLines(std::io::BufWriter::new(out));
    let written = match a.scenario {
        SimScene::Single(s) => s.simulate_to(a.seed, a.steps, &mut sink),
        SimScene::TwoPsm { eye_in_hand } => {
            // Held in memory: at most MAX_STEPS frames.
            if a.steps > lumped_tools::sim::MAX_STEPS {
                return Err(format!("the two-PSM scene writes at most {} frames", lumped_tools::sim::MAX_STEPS));
            }
            let seq = lumped_tools::sim::two_psm::simulate(&lumped_tools::sim::dvrk::Params::paper(), eye_in_hand, a.seed, a.steps);
            sink.0.write_all(seq.to_jsonl().as_bytes())
        }
    };
    match written.and_then(|()| sink.0.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(place),
    }
}

fn cmd_reproduce(a: ReproduceArgs, quiet: bool) -> Result<(), String> {
    use lumped_tools::reproduce::{run_with_progress, tables, write_outputs, Settings, CONFIGS};
    use lumped_tools::reproduce_tools as two;
    let mut s = Settings { trials: a.trials, steps: a.steps, particles: a.particles, ..Settings::default() };
    if let Some(t) = a.threads {
        s.threads = t;
    }
    // Every scene by default; else those named (the two-PSM scenes, each
    // eye_in_hand flag, apart).
    let mut two_psm = vec![false, true];
    if !a.scenario.is_empty() {
        s.scenarios = a.scenario.iter().filter_map(|x| if let SimScene::Single(s) = x { Some(*s) } else { None }).collect();
        two_psm = a.scenario.iter().filter_map(|x| if let SimScene::TwoPsm { eye_in_hand } = x { Some(*eye_in_hand) } else { None }).collect();
    }
    if !quiet {
        let scenes = s.scenarios.len() + two_psm.len();
        eprintln!("lumped reproduce: {} trials x {} configurations x {scenes} scenarios on {} threads", s.trials, CONFIGS.len(), s.threads);
    }
    let start = std::time::Instant::now();
    let bar = progress_bar(quiet, 0, "runs");
    let results = run_with_progress(&s, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })
    .map_err(|e| e.to_string())?;
    let tools = two::run(&s, &two_psm, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let text = format!("{}{}", tables(&results), if tools.is_empty() { String::new() } else { format!("\n## Two PSMs under one endoscope\n{}", two::tables(&tools)) });
    println!("{text}");
    let place = |e: std::io::Error| format!("{}: {e}", a.out.display());
    let mut files = write_outputs(&results, &a.out).map_err(place)?;
    if !tools.is_empty() {
        files.extend(two::write_outputs(&tools, &a.out).map_err(place)?);
        std::fs::write(a.out.join("results.md"), &text).map_err(place)?;
    }
    println!("wrote:");
    for f in files {
        println!("  {}", f.display());
    }
    if !quiet {
        eprintln!("done in {:.0} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

/// Seconds as us or ms.
fn human(s: f64) -> String {
    if s < 1e-3 {
        format!("{:.0} us", s * 1e6)
    } else {
        format!("{:.2} ms", s * 1e3)
    }
}

fn cmd_bench(a: BenchArgs, quiet: bool) -> Result<(), String> {
    use lumped_tools::bench::{fma_throughput, frame_counts, time_steps};
    let dir = data_dir();
    let load = |stem: &str| {
        let p = dir.join("sequences").join(format!("{stem}.jsonl"));
        Sequence::load(&p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let scenes = [("stationary", load("psm_stationary_seed1")?), ("camera on the ECM", load("psm_eye_in_hand_seed1")?)];
    let modes = [(Mode::Lumped, "Lumped Error"), (Mode::LumpedJoints, "Lumped Error + Observable Joints"), (Mode::AllUnknowns, "All Unknowns")];
    let key = |m: &str, s: &str, p: &str| format!("{m} / {s} / {p}");
    if let Some(out) = a.count_flops {
        if !lumped::flops::ENABLED {
            return Err("--count-flops needs a build with feature `flops` (scripts/bench.sh does it)".into());
        }
        let mut map = serde_json::Map::new();
        for (mode, mname) in modes {
            for (sname, seq) in &scenes {
                for single in [false, true] {
                    let n = 1000;
                    let t = time_steps(seq, mode, single, n, 1, 10, 10)?;
                    let per = t.flops_per_frame.unwrap_or(0.0) / n as f64;
                    map.insert(key(mname, sname, if single { "f32" } else { "f64" }), serde_json::json!(per));
                }
            }
        }
        std::fs::write(&out, serde_json::Value::Object(map).to_string()).map_err(|e| format!("{}: {e}", out.display()))?;
        if !quiet {
            eprintln!("flops per particle and frame written to {}", out.display());
        }
        return Ok(());
    }
    let flops: serde_json::Map<String, serde_json::Value> = match &a.flops {
        Some(f) => {
            let text = std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?
        }
        None => Default::default(),
    };
    let peak = fma_throughput();
    println!(
        "One core's peak vector throughput (fused multiply-adds, {}): {:.1} Gflop/s in f64, {:.1} Gflop/s in f32\n",
        peak.isa,
        peak.f64 / 1e9,
        peak.f32 / 1e9
    );
    let counts: &[usize] = if a.quick { &[100, 1000] } else { &[100, 1000, 10_000, 100_000] };
    println!("| configuration | camera | precision | N | per frame: median [p10, p90] | per particle | flops per particle | x limit |");
    println!("|---|---|---|---|---|---|---|---|");
    for (mode, mname) in modes {
        for (sname, seq) in &scenes {
            for single in [false, true] {
                let prec = if single { "f32" } else { "f64" };
                for &n in counts {
                    let (warm, steps) = frame_counts(n);
                    let (warm, steps) = if a.quick { (warm / 2, steps / 2) } else { (warm, steps) };
                    let t = time_steps(seq, mode, single, n, 1, warm, steps)?;
                    let med = t.quantile(0.5);
                    let per_particle = flops.get(&key(mname, sname, prec)).and_then(|v| v.as_f64());
                    let peak = if single { peak.f32 } else { peak.f64 };
                    let limit = per_particle.map_or("-".into(), |f| format!("{:.0}x", med / (f * n as f64 / peak)));
                    println!(
                        "| {mname} | {sname} | {prec} | {n} | {} [{}, {}] | {:.3} us | {} | {limit} |",
                        human(med),
                        human(t.quantile(0.1)),
                        human(t.quantile(0.9)),
                        med / n as f64 * 1e6,
                        per_particle.map_or("-".into(), |f| format!("{f:.0}")),
                    );
                }
            }
        }
    }
    println!("\nThreads (Lumped Error + Observable Joints, stationary, f64; estimates identical for any count):\n");
    println!("| N | 1 thread | 2 threads | speed-up |");
    println!("|---|---|---|---|");
    let seq = &scenes[0].1;
    for &n in if a.quick { &[10_000usize][..] } else { &[10_000usize, 100_000][..] } {
        let (warm, steps) = frame_counts(n);
        let one = time_steps(seq, Mode::LumpedJoints, false, n, 1, warm, steps)?.quantile(0.5);
        let two = time_steps(seq, Mode::LumpedJoints, false, n, 2, warm, steps)?.quantile(0.5);
        println!("| {n} | {} | {} | {:.2}x |", human(one), human(two), one / two);
    }
    Ok(())
}

/// A dVRK arm configuration as `lumped dvrk` and `lumped replay --dvrk-arm`
/// load it (`share`: default the configuration's folder's parent), its
/// skipped keys named on standard error unless `quiet`.
fn load_dvrk(arm_config: &Path, share: Option<PathBuf>, tool: Option<&str>, quiet: bool) -> Result<lumped_tools::dvrk::DvrkRobot<f64>, String> {
    let share = share.unwrap_or_else(|| lumped_tools::dvrk::share_of(arm_config));
    let r = lumped_tools::dvrk::load_arm::<f64>(&share, arm_config, tool).map_err(|e| e.to_string())?;
    if !quiet {
        for k in &r.skipped {
            eprintln!("skipped key {k}");
        }
    }
    Ok(r)
}

/// `lumped dvrk`: `Ok(false)` when keys were skipped (exit status 2).
fn cmd_dvrk(a: DvrkArgs, quiet: bool) -> Result<bool, String> {
    use lumped::kinematics::Kinematics;
    let r = load_dvrk(&a.arm_config, a.share, a.tool.as_deref(), quiet)?;
    let c = &r.chain;
    let limits = |k: usize| c.reading_limits(k).map(|(lo, hi)| [lo, hi]);
    let zero = vec![0.0; c.reading_count()];
    let ee = lumped::se3::rows_from_pose(&c.end_effector_pose(0, &zero));
    if a.json {
        let rows: Vec<_> = c
            .rows()
            .iter()
            .enumerate()
            .map(|(k, row)| serde_json::json!({
                "type": format!("{:?}", row.kind).to_lowercase(), "alpha": row.alpha, "a": row.a, "theta": row.theta,
                "d": row.d, "offset": row.offset, "limits": limits(k),
            }))
            .collect();
        let jaw = c.has_symmetric_jaw().then(|| serde_json::json!({"limits": limits(c.joint_count())}));
        let out = serde_json::json!({
            "rows": rows, "jaw": jaw, "readings": c.reading_count(),
            "end_effector_at_zero": ee, "skipped_keys": r.skipped,
        });
        println!("{out}");
    } else {
        println!("{} DH rows, {} readings", c.joint_count(), c.reading_count());
        let lim = |k| limits(k).map_or("unbounded".to_string(), |[a, b]| format!("[{a}, {b}]"));
        for (k, row) in c.rows().iter().enumerate() {
            println!("  {k}: {:?} alpha {} a {} theta {} d {} offset {}  limits {}", row.kind, row.alpha, row.a, row.theta, row.d, row.offset, lim(k));
        }
        if c.has_symmetric_jaw() {
            println!("  {}: jaw (symmetric)  limits {}", c.joint_count(), lim(c.joint_count()));
        }
        println!("end effector at zero readings (base frame, rows):");
        for row in ee {
            println!("  {row:?}");
        }
    }
    Ok(r.skipped.is_empty())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let quiet = cli.quiet;
    let result = match cli.command {
        Command::Replay(a) => cmd_replay(a, quiet),
        Command::Evaluate(a) => cmd_evaluate(a, quiet),
        Command::Simulate(a) => cmd_simulate(a),
        Command::Reproduce(a) => cmd_reproduce(a, quiet),
        Command::Bench(a) => cmd_bench(a, quiet),
        Command::Dvrk(a) => match cmd_dvrk(a, quiet) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(2),
            Err(e) => Err(e),
        },
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "lumped", &mut std::io::stdout());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lumped: {e}");
            ExitCode::FAILURE
        }
    }
}

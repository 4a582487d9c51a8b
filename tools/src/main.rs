//! `lumped`: the command-line program: replay, evaluate, simulate, reproduce.

use lumped::Mode;
use lumped_tools::format::Sequence;
use lumped_tools::replay::{replay, Options};
use lumped_tools::sim::Scenario;
use std::io::Write;
use std::process::ExitCode;

const USAGE: &str = "usage:
  lumped replay SEQUENCE.jsonl [--mode lumped|lumped-joints|all-unknowns] [--particles N] [--seed S] [--f32] [--threads T]
      Reads a FORMATS.md sequence and writes one estimate per frame (JSON Lines) to standard output.
      Any particle count up to 2,000,000; --threads spreads each step over T threads (same estimates).
  lumped evaluate [SEQUENCE.jsonl ...] [--seeds K] [--particles N] [--mode M ...] [--sensitivity]
      Compares calibration only and the paper's three configurations on sequences with
      ground truth (default: the sample sequences in $LUMPED_DATA or ../shared/data):
      median end-effector error over frames 100-139, per seed, with the median and the worst
      seed (--mode, repeatable: only those configurations). --sensitivity repeats it with the
      header's gains (gammas) and walk deviations each halved and doubled.
  lumped simulate [--scenario stationary|eye-in-hand|baxter|baxter-paper-sum] [--seed S] [--steps N] [--out FILE]
      Writes one simulated trial of the paper's experiments as a FORMATS.md sequence
      with ground truth (default: stationary, seed 1, 140 frames, standard output).
  lumped reproduce [--out DIR] [--trials K] [--threads T] [--particles N] [--scenario NAME ...]
      The paper's evaluation: K trials (default 50) of every scenario under calibration
      only, All Unknowns, Lumped Error and Lumped Error + Observable Joints; prints the
      tables and writes plots (SVG), results.md and trials.csv into DIR (default results).
  lumped bench [--quick] [--flops FILE] [--count-flops FILE]
      Time per frame and per particle of every configuration, camera case, precision and
      N in 100..100,000 on the sample sequences, threads, and the limit ratio against one
      core's measured vector throughput (flop counts from a `flops` build: scripts/bench.sh).
  lumped dvrk ARM_CONFIG.json [--share DIR] [--tool NAME:MODEL[version]]
      Loads a dVRK arm configuration (share/arm/*.json: its kinematic file, its tool through
      share/tool/index.json; --share defaults to the file's folder's parent) and prints the
      chain: DH rows, joint limits, the end effector at zero readings. Keys the loader
      skipped go to standard error, and make the exit status 2.";

fn parse_mode(s: &str) -> Option<Mode> {
    match s {
        "lumped" => Some(Mode::Lumped),
        "lumped-joints" => Some(Mode::LumpedJoints),
        "all-unknowns" => Some(Mode::AllUnknowns),
        _ => None,
    }
}

fn cmd_replay(args: &[String]) -> Result<(), String> {
    let mut path = None;
    let mut opts = Options::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--mode" => {
                let v = value("--mode")?;
                opts.mode = parse_mode(&v).ok_or(format!("unknown mode {v:?} (lumped, lumped-joints, all-unknowns)"))?;
            }
            "--particles" => {
                let v = value("--particles")?;
                let n: usize = v.parse().map_err(|_| format!("--particles takes a positive whole number, not {v:?}"))?;
                if n == 0 {
                    return Err("--particles must be at least 1".into());
                }
                opts.particles = Some(n);
            }
            "--seed" => opts.seed = parse_seed(it.next())?,
            "--f32" => opts.single_precision = true,
            "--threads" => {
                let v = value("--threads")?;
                opts.threads = v
                    .parse()
                    .ok()
                    .filter(|t| (1..=lumped::filter::MAX_THREADS).contains(t))
                    .ok_or(format!("--threads takes a whole number from 1 to {}, not {v:?}", lumped::filter::MAX_THREADS))?;
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n{USAGE}")),
            s if path.is_none() => path = Some(s.to_string()),
            s => return Err(format!("unexpected argument {s:?}\n{USAGE}")),
        }
    }
    let path = path.ok_or(format!("replay needs a sequence file\n{USAGE}"))?;
    let seq = Sequence::load(std::path::Path::new(&path)).map_err(|e| format!("{path}: {e}"))?;
    let out = replay(&seq, opts).map_err(|e| format!("{path}: {e}"))?;
    for (i, e) in &out.refused {
        // Frame i is on line i + 2 (line 1 is the header).
        eprintln!("{path}: line {}: frame refused: {e}; estimate carried over", i + 2);
    }
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for e in &out.estimates {
        let line = serde_json::to_string(e).map_err(|e| e.to_string())?;
        writeln!(w, "{line}").map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
}

/// `lumped bench`: see `lumped_tools::bench`.
fn cmd_bench(args: &[String]) -> Result<(), String> {
    use lumped_tools::bench::{fma_throughput, frame_counts, time_steps};
    let (mut quick, mut flops_out, mut flops_in) = (false, None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--count-flops" => flops_out = Some(it.next().ok_or("--count-flops needs a file")?.clone()),
            "--flops" => flops_in = Some(it.next().ok_or("--flops needs a file")?.clone()),
            s => return Err(format!("unknown option {s}\n{USAGE}")),
        }
    }
    let dir = data_dir();
    let load = |stem: &str| {
        let p = dir.join("sequences").join(format!("{stem}.jsonl"));
        Sequence::load(&p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let scenes = [("stationary", load("psm_stationary_seed1")?), ("camera on the ECM", load("psm_eye_in_hand_seed1")?)];
    let modes = [(Mode::Lumped, "Lumped Error"), (Mode::LumpedJoints, "Lumped Error + Observable Joints"), (Mode::AllUnknowns, "All Unknowns")];
    let key = |m: &str, s: &str, p: &str| format!("{m} / {s} / {p}");
    if let Some(out) = flops_out {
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
        std::fs::write(&out, serde_json::Value::Object(map).to_string()).map_err(|e| format!("{out}: {e}"))?;
        eprintln!("flops per particle and frame written to {out}");
        return Ok(());
    }
    let flops: serde_json::Map<String, serde_json::Value> = match &flops_in {
        Some(f) => serde_json::from_str(&std::fs::read_to_string(f).map_err(|e| format!("{f}: {e}"))?).map_err(|e| format!("{f}: {e}"))?,
        None => Default::default(),
    };
    let peak = fma_throughput();
    println!(
        "One core's peak vector throughput (fused multiply-adds, {}): {:.1} Gflop/s in f64, {:.1} Gflop/s in f32\n",
        peak.isa,
        peak.f64 / 1e9,
        peak.f32 / 1e9
    );
    let counts: &[usize] = if quick { &[100, 1000] } else { &[100, 1000, 10_000, 100_000] };
    println!("| configuration | camera | precision | N | per frame: median [p10, p90] | per particle | flops per particle | x limit |");
    println!("|---|---|---|---|---|---|---|---|");
    for (mode, mname) in modes {
        for (sname, seq) in &scenes {
            for single in [false, true] {
                let prec = if single { "f32" } else { "f64" };
                for &n in counts {
                    let (warm, steps) = frame_counts(n);
                    let (warm, steps) = if quick { (warm / 2, steps / 2) } else { (warm, steps) };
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
    for &n in if quick { &[10_000usize][..] } else { &[10_000usize, 100_000][..] } {
        let (warm, steps) = frame_counts(n);
        let one = time_steps(seq, Mode::LumpedJoints, false, n, 1, warm, steps)?.quantile(0.5);
        let two = time_steps(seq, Mode::LumpedJoints, false, n, 2, warm, steps)?.quantile(0.5);
        println!("| {n} | {} | {} | {:.2}x |", human(one), human(two), one / two);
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

fn data_dir() -> std::path::PathBuf {
    std::env::var("LUMPED_DATA").map(std::path::PathBuf::from).unwrap_or_else(|_| {
        let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
        d.canonicalize().unwrap_or(d)
    })
}

fn default_sequences() -> Vec<std::path::PathBuf> {
    let dir = data_dir();
    let mut v: Vec<_> = std::fs::read_dir(dir.join("sequences"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "jsonl")).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fn cmd_evaluate(args: &[String]) -> Result<(), String> {
    let mut paths = Vec::new();
    let (mut seeds, mut particles) = (3u64, None);
    let mut modes = Vec::new();
    let mut sensitivity = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seeds" => seeds = positive("--seeds", it.next())? as u64,
            "--mode" => {
                let v = it.next().ok_or("--mode needs a value")?;
                modes.push(parse_mode(v).ok_or(format!("unknown mode {v:?} (lumped, lumped-joints or all-unknowns)"))?);
            }
            "--particles" => particles = Some(positive("--particles", it.next())?),
            "--sensitivity" => sensitivity = true,
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n{USAGE}")),
            s => paths.push(std::path::PathBuf::from(s)),
        }
    }
    if paths.is_empty() {
        paths = default_sequences();
        if paths.is_empty() {
            return Err("no sequences given and none found in $LUMPED_DATA or ../shared/data/sequences".into());
        }
    }
    if modes.is_empty() {
        modes = lumped_tools::evaluate::CONFIGURATIONS.iter().map(|(_, m)| *m).collect();
    }
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(" ");
    if sensitivity {
        println!("| sequence | settings | configuration | position median / worst (mm) | orientation median / worst (deg) |");
        println!("|---|---|---|---|---|");
    }
    for path in paths {
        let seq = Sequence::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        if sensitivity {
            let name = path.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
            for (label, gammas, walk) in lumped_tools::evaluate::SENSITIVITY {
                let scaled =
                    lumped_tools::evaluate::with_scaled_settings(&seq, gammas, walk).map_err(|e| format!("{}: {e}", path.display()))?;
                let rows = lumped_tools::evaluate::compare(&scaled, 0..seeds, particles, &modes)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                for r in rows.iter().skip(1) {
                    println!("| {name} | {label} | {} | {} |", r.name, r.summary());
                }
            }
            continue;
        }
        let rows = lumped_tools::evaluate::compare(&seq, 0..seeds, particles, &modes).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("\n{} (n_b = {}, median over frames 100-139; one value per seed)\n", path.display(), seq.header.n_b);
        println!("| configuration | position median / worst (mm) | orientation median / worst (deg) | position per seed (mm) | orientation per seed (deg) | time per frame (ms) |");
        println!("|---|---|---|---|---|---|");
        for r in rows {
            let ms = if r.step_us > 0.0 { format!("{:.1}", r.step_us / 1e3) } else { "-".into() };
            println!("| {} | {} | {} | {} | {} |", r.name, r.summary(), fmt(&r.position_mm), fmt(&r.orientation_deg), ms);
        }
    }
    Ok(())
}

fn parse_seed(v: Option<&String>) -> Result<u64, String> {
    let v = v.ok_or("--seed needs a value")?;
    v.parse().map_err(|_| format!("--seed takes a whole number, not {v:?}"))
}

fn positive(name: &str, v: Option<&String>) -> Result<usize, String> {
    let v = v.ok_or(format!("{name} needs a value"))?;
    v.parse().ok().filter(|&k: &usize| k > 0).ok_or(format!("{name} takes a positive whole number, not {v:?}"))
}

fn scenario(v: Option<&String>) -> Result<Scenario, String> {
    let v = v.ok_or("--scenario needs a value")?;
    let names: Vec<&str> = Scenario::ALL.iter().map(|s| s.name()).collect();
    Scenario::parse(v).ok_or(format!("unknown scenario {v:?} ({})", names.join(", ")))
}

fn cmd_simulate(args: &[String]) -> Result<(), String> {
    let (mut sc, mut seed, mut steps, mut out) = (Scenario::Stationary, 1u64, lumped_tools::sim::STEPS, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--scenario" => sc = scenario(it.next())?,
            "--seed" => seed = parse_seed(it.next())?,
            "--steps" => steps = positive("--steps", it.next())?,
            "--out" => out = Some(it.next().ok_or("--out needs a file")?.clone()),
            s => return Err(format!("unexpected argument {s:?}\n{USAGE}")),
        }
    }
    let text = sc.simulate(seed, steps).to_jsonl();
    match out {
        Some(path) => std::fs::write(&path, text).map_err(|e| format!("{path}: {e}")),
        None => std::io::stdout().write_all(text.as_bytes()).map_err(|e| e.to_string()),
    }
}

fn cmd_reproduce(args: &[String]) -> Result<(), String> {
    let mut s = lumped_tools::reproduce::Settings::default();
    let mut out = std::path::PathBuf::from("results");
    let mut chosen = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().ok_or("--out needs a folder")?.into(),
            "--trials" => s.trials = positive("--trials", it.next())?,
            "--threads" => s.threads = positive("--threads", it.next())?,
            "--particles" => s.particles = Some(positive("--particles", it.next())?),
            "--steps" => s.steps = positive("--steps", it.next())?,
            "--scenario" => chosen.push(scenario(it.next())?),
            "--quiet" => s.progress = false,
            x => return Err(format!("unexpected argument {x:?}\n{USAGE}")),
        }
    }
    if !chosen.is_empty() {
        s.scenarios = chosen;
    }
    eprintln!(
        "lumped reproduce: {} trials x {} configurations x {} scenarios on {} threads",
        s.trials,
        lumped_tools::reproduce::CONFIGS.len(),
        s.scenarios.len(),
        s.threads
    );
    let start = std::time::Instant::now();
    let results = lumped_tools::reproduce::run(&s).map_err(|e| e.to_string())?;
    println!("{}", lumped_tools::reproduce::tables(&results));
    let files = lumped_tools::reproduce::write_outputs(&results, &out).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote:");
    for f in files {
        println!("  {}", f.display());
    }
    eprintln!("done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}

fn cmd_dvrk(args: &[String]) -> Result<bool, String> {
    use lumped::kinematics::Kinematics;
    let (mut arm, mut share, mut tool) = (None, None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--share" => share = Some(std::path::PathBuf::from(it.next().ok_or("--share needs a folder")?)),
            "--tool" => tool = Some(it.next().ok_or("--tool needs NAME:MODEL")?.clone()),
            s if s.starts_with("--") => return Err(format!("unknown option {s:?}")),
            s => arm = Some(std::path::PathBuf::from(s)),
        }
    }
    let arm = arm.ok_or("dvrk needs an arm configuration file")?;
    let share = share.unwrap_or_else(|| lumped_tools::dvrk::share_of(&arm));
    let r = lumped_tools::dvrk::load_arm::<f64>(&share, &arm, tool.as_deref()).map_err(|e| e.to_string())?;
    println!("{} DH rows, {} readings", r.chain.joint_count(), r.chain.reading_count());
    for (k, row) in r.chain.rows().iter().enumerate() {
        let lim = r.chain.reading_limits(k).map_or("unbounded".to_string(), |(a, b)| format!("[{a}, {b}]"));
        println!("  {k}: {:?} alpha {} a {} theta {} d {} offset {}  limits {lim}", row.kind, row.alpha, row.a, row.theta, row.d, row.offset);
    }
    if r.chain.has_symmetric_jaw() {
        let k = r.chain.joint_count();
        let lim = r.chain.reading_limits(k).map_or("unbounded".to_string(), |(a, b)| format!("[{a}, {b}]"));
        println!("  {k}: jaw (symmetric)  limits {lim}");
    }
    let zero = vec![0.0; r.chain.reading_count()];
    let ee = lumped::se3::rows_from_pose(&r.chain.end_effector_pose(0, &zero));
    println!("end effector at zero readings (base frame, rows):");
    for row in ee {
        println!("  {row:?}");
    }
    for k in &r.skipped {
        eprintln!("skipped key {k}");
    }
    Ok(r.skipped.is_empty())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("replay") => cmd_replay(&args[1..]),
        Some("evaluate") => cmd_evaluate(&args[1..]),
        Some("simulate") => cmd_simulate(&args[1..]),
        Some("reproduce") => cmd_reproduce(&args[1..]),
        Some("bench") => cmd_bench(&args[1..]),
        Some("dvrk") => match cmd_dvrk(&args[1..]) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(2),
            Err(e) => Err(e),
        },
        Some("-h" | "--help" | "help") => {
            println!("{USAGE}");
            Ok(())
        }
        _ => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lumped: {e}");
            ExitCode::FAILURE
        }
    }
}

//! `lumped`: the command-line program (replay; more subcommands to come).

use lumped::Mode;
use lumped_tools::format::Sequence;
use lumped_tools::replay::{replay, Options};
use std::io::Write;
use std::process::ExitCode;

const USAGE: &str = "usage:
  lumped replay SEQUENCE.jsonl [--mode lumped|lumped-joints|all-unknowns] [--particles N] [--seed S] [--f32]
      Reads a FORMATS.md sequence and writes one estimate per frame (JSON Lines) to standard output.
  lumped evaluate [SEQUENCE.jsonl ...] [--seeds K] [--particles N]
      Compares calibration only and the paper's three configurations on sequences with
      ground truth (default: the sample sequences in $LUMPED_DATA or ../shared/data):
      median end-effector error over frames 100-139, per seed.";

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
            "--seed" => {
                let v = value("--seed")?;
                opts.seed = v.parse().map_err(|_| format!("--seed takes a whole number, not {v:?}"))?;
            }
            "--f32" => opts.single_precision = true,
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
        eprintln!("{path}: line {}: frame refused ({e:?}); estimate carried over", i + 2);
    }
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for e in &out.estimates {
        let line = serde_json::to_string(e).map_err(|e| e.to_string())?;
        writeln!(w, "{line}").map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
}

fn default_sequences() -> Vec<std::path::PathBuf> {
    let dir = std::env::var("LUMPED_DATA").map(std::path::PathBuf::from).unwrap_or_else(|_| {
        let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
        d.canonicalize().unwrap_or(d)
    });
    let mut v: Vec<_> = std::fs::read_dir(dir.join("sequences"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "jsonl")).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fn cmd_evaluate(args: &[String]) -> Result<(), String> {
    let mut paths = Vec::new();
    let (mut seeds, mut particles) = (3u64, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seeds" => {
                let v = it.next().ok_or("--seeds needs a value")?;
                seeds = v.parse().ok().filter(|&k| k > 0).ok_or(format!("--seeds takes a positive whole number, not {v:?}"))?;
            }
            "--particles" => {
                let v = it.next().ok_or("--particles needs a value")?;
                particles = Some(v.parse().ok().filter(|&k: &usize| k > 0).ok_or(format!("--particles takes a positive whole number, not {v:?}"))?);
            }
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
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(" ");
    for path in paths {
        let seq = Sequence::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let rows = lumped_tools::evaluate::compare(&seq, 0..seeds, particles).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("\n{} (n_b = {}, median over frames 100-139; one value per seed)\n", path.display(), seq.header.n_b);
        println!("| configuration | position error (mm) | orientation error (deg) | time per frame (ms) |");
        println!("|---|---|---|---|");
        for r in rows {
            let ms = if r.step_us > 0.0 { format!("{:.1}", r.step_us / 1e3) } else { "-".into() };
            println!("| {} | {} | {} | {} |", r.name, fmt(&r.position_mm), fmt(&r.orientation_deg), ms);
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("replay") => cmd_replay(&args[1..]),
        Some("evaluate") => cmd_evaluate(&args[1..]),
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

//! `lumped`: the command-line program (replay; more subcommands to come).

use lumped::Mode;
use lumped_tools::format::Sequence;
use lumped_tools::replay::{replay, Options};
use std::io::Write;
use std::process::ExitCode;

const USAGE: &str = "usage:
  lumped replay SEQUENCE.jsonl [--mode lumped|lumped-joints|all-unknowns] [--particles N] [--seed S] [--f32]

Reads a FORMATS.md sequence and writes one estimate per frame (JSON Lines) to standard output.";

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

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("replay") => cmd_replay(&args[1..]),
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

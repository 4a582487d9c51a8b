//! The `lumped replay` command as FORMATS.md specifies it.

use std::path::PathBuf;
use std::process::Command;

fn data(stem: &str) -> PathBuf {
    let p = lumped_tools::data_dir().join("sequences").join(format!("{stem}.jsonl"));
    assert!(p.is_file(), "missing fixture {}", p.display());
    p
}

fn lumped(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_lumped")).args(args).output().expect("run lumped")
}

#[test]
fn replay_writes_one_estimate_per_frame() {
    let seq = data("psm_stationary_seed1");
    let out = lumped(&["replay", seq.to_str().unwrap(), "--mode", "lumped-joints", "--particles", "200", "--seed", "7"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let frames = std::fs::read_to_string(&seq).unwrap().lines().count() - 1;
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), frames);
    for l in &lines {
        for key in ["t", "camera_from_end_effector", "lumped", "joint_errors", "effective_particles", "step_us"] {
            assert!(l.get(key).is_some(), "missing {key}: {l}");
        }
        // Observable joints of the PSM: wrist pitch, wrist yaw, jaw.
        assert_eq!(l["joint_errors"].as_array().unwrap().len(), 3);
        assert_eq!(l["camera_from_end_effector"][3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    }
}

#[test]
fn bad_files_name_line_and_field() {
    let seq = data("psm_stationary_seed1");
    let text = std::fs::read_to_string(&seq).unwrap();
    let dir = std::env::temp_dir().join(format!("lumped-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Line 5 (the 4th frame): a reading that is not a number.
    lines[4] = lines[4].replacen("\"joints\":[", "\"joints\":[\"x\",", 1);
    let bad = dir.join("bad.jsonl");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let out = lumped(&["replay", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 5") && err.contains("joints"), "{err}");
    assert!(out.stdout.is_empty());

    // A wrong reading count on line 3.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[2] = lines[2].replacen("\"joints\":[", "\"joints\":[0.1,", 1);
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let err = String::from_utf8_lossy(&lumped(&["replay", bad.to_str().unwrap()]).stderr).to_string();
    assert!(err.contains("line 3") && err.contains("joints") && err.contains("8 readings"), "{err}");

    // A header that is not a sequence.
    std::fs::write(&bad, "{\"format\":\"other\",\"version\":1}\n").unwrap();
    let err = String::from_utf8_lossy(&lumped(&["replay", bad.to_str().unwrap()]).stderr).to_string();
    assert!(err.contains("line 1") && err.contains("robot"), "{err}");

    // Unknown options and modes are usage errors that name the bad value
    // and the good ones (exit status 2, clap's).
    let out = lumped(&["replay", seq.to_str().unwrap(), "--mode", "everything"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("'everything'") && err.contains("lumped-joints") && err.contains("all-unknowns"), "{err}");
    let out = lumped(&["replay", seq.to_str().unwrap(), "--particles", "0"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("'0'"));
    let out = lumped(&["replay", seq.to_str().unwrap(), "--fast"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--fast"));
    let out = lumped(&["replay", "/nonexistent.jsonl"]);
    assert!(!out.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn simulate_writes_a_sequence_replay_reads() {
    let dir = std::env::temp_dir().join(format!("lumped-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let seq = dir.join("eye.jsonl");
    let out = lumped(&["simulate", "--scenario", "eye-in-hand", "--seed", "3", "--steps", "25", "--out", seq.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&seq).unwrap();
    assert_eq!(text.lines().count(), 26, "header and 25 frames");
    let header: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(header["format"], "lumped-sequence");
    assert!(header.get("camera_arm").is_some() && header.get("camera_base_from_base").is_some());
    let out = lumped(&["replay", seq.to_str().unwrap(), "--particles", "100"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 25);
    // The same seed writes the same scene.
    let again = lumped(&["simulate", "--scenario", "eye-in-hand", "--seed", "3", "--steps", "25"]);
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);
    // Beyond the streaming bound (10 million frames) is refused up front.
    let huge = lumped(&["simulate", "--steps", "1000000000"]);
    assert!(!huge.status.success() && String::from_utf8_lossy(&huge.stderr).contains("1000000000"));
    let bad = lumped(&["simulate", "--scenario", "moon"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("unknown scenario"));
}

/// `simulate` streams: the header and the first frames of a 10-million
/// frame scene (some 15 GB of text, held in memory it could not be) arrive
/// while it is still running, and a reader that stops early (`| head`)
/// ends it without an error.
#[test]
fn simulate_streams_its_frames() {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_lumped"))
        .args(["simulate", "--steps", "10000000"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let header: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(header["format"], "lumped-sequence");
    for t in 0..3 {
        let frame: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        assert!((frame["t"].as_f64().unwrap() - t as f64 / 30.0).abs() < 1e-12, "{frame}");
    }
    assert!(child.try_wait().unwrap().is_none(), "still writing frames");
    drop(lines); // closes the pipe: the next write fails with a broken pipe
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success() && out.stderr.is_empty(), "{out:?}");
}

/// Lines are bounded (a 5 MiB line is refused by number, not read into
/// memory), a byte-order mark and CRLF line ends are read, and replay
/// writes nothing for a file that goes bad after good frames.
#[test]
fn line_limits_bom_and_crlf() {
    let seq = data("psm_stationary_seed1");
    let text = std::fs::read_to_string(&seq).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let dir = std::env::temp_dir().join(format!("lumped-lines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("x.jsonl");
    let replay = |body: &str| {
        std::fs::write(&file, body).unwrap();
        lumped(&["replay", file.to_str().unwrap(), "--particles", "20"])
    };
    let long = format!("{}\n{}\n{}\n", lines[0], lines[1], " ".repeat(5 << 20));
    let out = replay(&long);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.contains("line 3") && err.contains("longer than"), "{err}");
    assert!(out.stdout.is_empty(), "no estimates for a bad file");
    let crlf = format!("\u{feff}{}\r\n", lines[..6].join("\r\n"));
    let out = replay(&crlf);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 5);
    std::fs::remove_dir_all(&dir).ok();
}

/// `--help` per command, `--version`, shell completions.
#[test]
fn help_version_and_completions() {
    let text = |args: &[&str]| {
        let out = lumped(args);
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let help = text(&["--help"]);
    for cmd in ["replay", "evaluate", "simulate", "reproduce", "bench", "dvrk", "completions"] {
        assert!(help.contains(&format!("  {cmd} ")), "{cmd} missing from --help:\n{help}");
    }
    let replay = text(&["replay", "--help"]);
    for opt in ["--mode", "--particles", "--seed", "--f32", "--threads", "lumped-joints"] {
        assert!(replay.contains(opt), "{opt} missing from replay --help:\n{replay}");
    }
    assert_eq!(text(&["--version"]).trim(), format!("lumped {}", env!("CARGO_PKG_VERSION")));
    let bash = text(&["completions", "bash"]);
    assert!(bash.contains("complete") && bash.contains("reproduce") && bash.contains("--particles"));
}

/// `evaluate --json`: one JSON object per sequence whose numbers are the
/// tables'; `--quiet` leaves standard error empty.
#[test]
fn evaluate_json_and_quiet() {
    let seq = data("psm_stationary_seed1");
    let args = ["evaluate", seq.to_str().unwrap(), "--seeds", "2", "--particles", "100", "--mode", "lumped"];
    let table = lumped(&args);
    assert!(table.status.success(), "{}", String::from_utf8_lossy(&table.stderr));
    let table = String::from_utf8(table.stdout).unwrap();
    let json = lumped(&[&args[..], &["--json", "--quiet"]].concat());
    assert!(json.status.success() && json.stderr.is_empty(), "{}", String::from_utf8_lossy(&json.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8(json.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 1);
    let rows = lines[0]["rows"].as_array().unwrap();
    assert_eq!(rows.iter().map(|r| r["configuration"].as_str().unwrap()).collect::<Vec<_>>(), ["calibration only", "Lumped Error"]);
    // The per-seed positions, as the table prints them (2 decimals).
    let per_seed: Vec<String> = rows[1]["position_mm"].as_array().unwrap().iter().map(|x| format!("{:.2}", x.as_f64().unwrap())).collect();
    let want = format!("| {} |", per_seed.join(" "));
    assert!(table.contains(&want), "{want} not in\n{table}");
}

#[test]
fn reproduce_prints_tables_and_names_the_files_it_wrote() {
    let dir = std::env::temp_dir().join(format!("lumped-repro-{}", std::process::id()));
    let out = lumped(&[
        "reproduce", "--out", dir.to_str().unwrap(), "--trials", "1", "--steps", "30", "--particles", "100",
        "--scenario", "stationary", "--scenario", "baxter", "--scenario", "two-psm-eye-in-hand", "--quiet",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    for row in ["calibration only", "All Unknowns", "Lumped Error", "Lumped Error + Observable Joints"] {
        assert!(text.contains(&format!("| {row} |")), "missing row {row}:\n{text}");
    }
    let files: Vec<&str> = text.lines().skip_while(|l| *l != "wrote:").skip(1).map(str::trim).collect();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let body = std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{f}: {e}"));
        if f.ends_with(".svg") {
            assert!(body.starts_with("<svg") && body.trim_end().ends_with("</svg>"), "{f}");
        }
    }
    assert!(files.iter().any(|f| f.ends_with("stationary_error_over_time.svg")));
    assert!(files.iter().any(|f| f.ends_with("baxter_converged.svg")));
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 4, "one row per scenario, trial and configuration");
    // The two-PSM scene (several tools): its own table, plot and rows, one
    // per configuration and tool, and the same tables in results.md.
    assert!(text.contains("### Two PSMs, endoscope on the ECM") && text.contains("| Lumped Error | psm2 |"), "{text}");
    assert!(files.iter().any(|f| f.ends_with("two-psm-eye-in-hand_converged.svg")));
    let csv = std::fs::read_to_string(dir.join("two_psm_trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 2, "one row per configuration and tool");
    assert!(std::fs::read_to_string(dir.join("results.md")).unwrap().contains("## Two PSMs under one endoscope"));
}

#[test]
fn two_tools_simulate_replay_and_evaluate() {
    // A version 2 sequence (two PSMs) from `simulate`, replayed (one line
    // per frame with both tools) and evaluated per tool.
    let dir = std::env::temp_dir().join(format!("lumped-cli-tools-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two.jsonl");
    let p = path.to_str().unwrap();
    let out = lumped(&["simulate", "--scenario", "two-psm", "--seed", "4", "--steps", "110", "--out", p]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = lumped(&["replay", p, "--particles", "100", "--seed", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 110);
    assert!(lines.iter().all(|l| l["tools"].as_array().unwrap().len() == 2 && l["step_us"].as_f64().unwrap() > 0.0));
    let out = lumped(&["evaluate", "-q", "--json", "--seeds", "1", "--particles", "300", "--mode", "lumped", p]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tools: Vec<serde_json::Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(tools.iter().map(|t| t["tool"].as_str().unwrap()).collect::<Vec<_>>(), ["psm1", "psm2"]);
    for t in &tools {
        let rows = t["rows"].as_array().unwrap();
        let names: Vec<&str> = rows.iter().map(|r| r["configuration"].as_str().unwrap()).collect();
        assert_eq!(names, ["calibration only", "Lumped Error, routed", "Lumped Error, alone"]);
        // Frames 100-109 (the window's part the file has): tracked far
        // better than calibration only, either way.
        let pos = |i: usize| rows[i]["position_mm"][0].as_f64().unwrap();
        assert!(pos(1) < 0.2 * pos(0) && pos(2) < 0.2 * pos(0), "{t}");
    }
    // On the ECM: --share-shake replays (and changes what is tracked), it
    // needs routing, and the evaluation gains the shared way with the
    // shake's error.
    let ecm = dir.join("ecm.jsonl");
    let e = ecm.to_str().unwrap();
    assert!(lumped(&["simulate", "--scenario", "two-psm-eye-in-hand", "--seed", "4", "--steps", "110", "--out", e]).status.success());
    let run = |extra: &[&str]| {
        let out = lumped(&[&["replay", e, "--particles", "100", "--seed", "1"], extra].concat());
        (out.status.success(), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
    };
    let ((ok_a, a, _), (ok_b, b, _)) = (run(&[]), run(&["--share-shake"]));
    assert!(ok_a && ok_b && a.lines().count() == 110 && b.lines().count() == 110 && a != b);
    let (ok, _, err) = run(&["--no-route", "--share-shake"]);
    assert!(!ok && err.contains("--share-shake goes with routing"), "{err}");
    let out = lumped(&["evaluate", "-q", "--json", "--seeds", "1", "--particles", "100", "--mode", "lumped", e]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let first: serde_json::Value = serde_json::from_str(String::from_utf8(out.stdout).unwrap().lines().next().unwrap()).unwrap();
    let rows = first["rows"].as_array().unwrap();
    assert_eq!(rows.iter().map(|r| r["configuration"].as_str().unwrap()).collect::<Vec<_>>(), ["calibration only", "Lumped Error, routed", "Lumped Error, alone", "Lumped Error, routed, shake shared"]);
    assert!(rows[1..].iter().all(|r| r["shake_error"][0].as_f64().is_some_and(|x| x > 0.0 && x < 1.5)), "{first}");
    let _ = std::fs::remove_dir_all(&dir);
}

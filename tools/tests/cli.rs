//! The `lumped replay` command as FORMATS.md specifies it.

use std::path::PathBuf;
use std::process::Command;

fn data(stem: &str) -> PathBuf {
    let d = std::env::var("LUMPED_DATA").map(PathBuf::from).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
    });
    let p = d.join("sequences").join(format!("{stem}.jsonl"));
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

    // Unknown options and modes are usage errors.
    let out = lumped(&["replay", seq.to_str().unwrap(), "--mode", "everything"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown mode"));
    let out = lumped(&["replay", "/nonexistent.jsonl"]);
    assert!(!out.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

//! The C and C++ clients, compiled against include/ and the static library
//! with -Wall -Wextra -Werror, run under AddressSanitizer + UBSan and under
//! valgrind; their tracking must beat calibration only.

use lumped_tools::evaluate::{calibration_only, converged_error, truth_poses, CONVERGED};
use lumped_tools::format::Sequence;
use std::path::{Path, PathBuf};
use std::process::Command;

/// System libraries a Rust static library needs (`--print native-static-libs`).
const NATIVE_LIBS: [&str; 6] = ["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl"];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn data(stem: &str) -> PathBuf {
    let p = lumped_tools::data_dir().join("sequences").join(format!("{stem}.jsonl"));
    assert!(p.is_file(), "missing fixture {}", p.display());
    p
}

/// target/<profile>/liblumped_ffi.a, built alongside this test.
fn static_lib() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().unwrap().parent().unwrap();
    let lib = profile_dir.join("liblumped_ffi.a");
    assert!(lib.is_file(), "{} not built: build it in the same profile first (`cargo build --workspace --profile ci --lib --bins --tests --examples`, as scripts/test.sh does)", lib.display());
    lib
}

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("lumped-c-clients-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Compiles `source` with `compiler` and the warnings-as-errors flags.
fn build(compiler: &str, std: &str, source: &Path, out: &Path, sanitize: bool) {
    let mut cmd = Command::new(compiler);
    cmd.arg(format!("-std={std}")).args(["-Wall", "-Wextra", "-Werror", "-g", "-O1"]);
    if sanitize {
        cmd.arg("-fsanitize=address,undefined").arg("-fno-sanitize-recover=all");
    }
    cmd.arg("-I").arg(repo().join("include")).arg(source).arg(static_lib()).args(NATIVE_LIBS).arg("-o").arg(out);
    let o = cmd.output().unwrap_or_else(|e| panic!("{compiler}: {e}"));
    assert!(o.status.success(), "{compiler} {}:\n{}", source.display(), String::from_utf8_lossy(&o.stderr));
}

fn run(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{cmd:?} failed:\n{stderr}\n{}", String::from_utf8_lossy(&o.stdout));
    String::from_utf8(o.stdout).unwrap()
}

/// The "converged <mm> <deg>" line.
fn converged(out: &str) -> (f64, f64) {
    let line = out.lines().find(|l| l.starts_with("converged ")).expect("a converged line");
    let v: Vec<f64> = line.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect();
    (v[0], v[1])
}

fn calibration_only_mm_deg(stem: &str) -> (f64, f64) {
    let seq = Sequence::load(&data(stem)).unwrap();
    let (t, r) = converged_error(&truth_poses(&seq).unwrap(), &calibration_only(&seq).unwrap(), CONVERGED);
    (t * 1e3, r.to_degrees())
}

#[test]
fn c_program_tracks_below_calibration_only_under_sanitizers() {
    let dir = out_dir();
    let exe = dir.join("track_sequence");
    build("gcc", "c99", &repo().join("c_examples/track_sequence.c"), &exe, true);
    for (stem, mode) in [("psm_stationary_seed1", "lumped-joints"), ("psm_eye_in_hand_seed1", "lumped")] {
        let out = run(Command::new(&exe).arg(data(stem)).arg(mode));
        assert_eq!(out.lines().filter(|l| l.contains(" error ") && l.contains(" ess=")).count(), 140, "one line per frame");
        let (mm, deg) = converged(&out);
        let (cal_mm, cal_deg) = calibration_only_mm_deg(stem);
        assert!(mm < cal_mm / 3.0 && deg < cal_deg / 2.0, "{stem}: {mm} mm {deg} deg vs calibration only {cal_mm} mm {cal_deg} deg");
    }
}

#[test]
fn cpp_wrapper_tracks_below_calibration_only_under_sanitizers() {
    let dir = out_dir();
    let exe = dir.join("track_sequence_cpp");
    build("g++", "c++17", &repo().join("c_examples/track_sequence.cpp"), &exe, true);
    let out = run(Command::new(&exe).arg(data("psm_stationary_seed2")));
    let (mm, deg) = converged(&out);
    let (cal_mm, cal_deg) = calibration_only_mm_deg("psm_stationary_seed2");
    assert!(mm < cal_mm / 3.0 && deg < cal_deg / 2.0, "{mm} mm {deg} deg vs calibration only {cal_mm} mm {cal_deg} deg");
    // The several-tools calls (two trackers of the one tool, 20 frames):
    // a stationary camera has no shake to share; on the ECM both trackers
    // are weighed on every frame but the first few, which may see nothing.
    assert!(out.contains("tools 20 0"), "{out}");
    let out = run(Command::new(&exe).arg(data("psm_eye_in_hand_seed1")).arg("200"));
    let weighed: usize = out.lines().find_map(|l| l.strip_prefix("tools 20 ")).and_then(|n| n.trim().parse().ok()).unwrap_or_else(|| panic!("{out}"));
    assert!(weighed >= 30, "{out}");
}

#[test]
fn control_loop_ticks_at_1khz_beside_the_stepping_thread_under_thread_sanitizer() {
    // The C++ control example: a 1 kHz loop asks a Corrector for the pose
    // every tick while another thread steps the tracker and hands each
    // correction over (a lock-free triple buffer). ThreadSanitizer checks
    // the hand-over; the poses at the frames' instants must track.
    let dir = out_dir();
    let exe = dir.join("control_loop");
    let mut cmd = Command::new("g++");
    cmd.args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-g", "-O1", "-fsanitize=thread", "-pthread"]);
    cmd.arg("-I").arg(repo().join("include")).arg(repo().join("c_examples/control_loop.cpp")).arg(static_lib()).args(NATIVE_LIBS).arg("-o").arg(&exe);
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "g++ control_loop.cpp:\n{}", String::from_utf8_lossy(&o.stderr));
    let out = run(Command::new(&exe).arg(data("psm_stationary_seed1")).arg("4").env("TSAN_OPTIONS", "halt_on_error=1"));
    let value = |key: &str| -> Vec<f64> {
        let line = out.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key:?} line in:\n{out}"));
        line[key.len()..].split_whitespace().filter_map(|x| x.parse().ok()).collect()
    };
    assert_eq!(value("ticks")[0], 4000.0, "{out}");
    let tick = value("tick us");
    assert!(tick[0] < 100.0, "the pose call's median tick {} us:\n{out}", tick[0]);
    let mm = value("frame-instant error mm median")[0];
    let (cal_mm, _) = calibration_only_mm_deg("psm_stationary_seed1");
    assert!(mm < cal_mm / 5.0, "{mm} mm at the frames' instants vs calibration only {cal_mm} mm:\n{out}");
}

#[test]
fn misuse_gets_the_documented_statuses_under_sanitizers() {
    let dir = out_dir();
    let exe = dir.join("api_checks");
    build("gcc", "c11", &repo().join("ffi/tests/c/api_checks.c"), &exe, true);
    let dvrk = repo().join("tests/fixtures/dvrk");
    let out = run(Command::new(&exe)
        .arg(data("psm_stationary_seed1"))
        .arg(dvrk.join("psm_arm.json"))
        .arg(dvrk.join("large_needle_driver.json"))
        .arg(dvrk.join("share")));
    assert!(out.contains(" passed, 0 failed"), "{out}");
}

#[test]
fn clients_run_clean_under_valgrind() {
    let dir = out_dir();
    for (src, exe, args) in [
        ("ffi/tests/c/api_checks.c", "api_checks_vg", vec![data("psm_stationary_seed1")]),
        ("c_examples/track_sequence.c", "track_vg", vec![data("psm_eye_in_hand_seed1"), "lumped-joints".into(), "100".into()]),
    ] {
        let exe = dir.join(exe);
        build("gcc", "c11", &repo().join(src), &exe, false);
        run(Command::new("valgrind")
            .args(["--error-exitcode=3", "--leak-check=full", "--errors-for-leak-kinds=definite", "-q"])
            .arg(&exe)
            .args(&args));
    }
}

#[test]
fn cmake_builds_the_examples_from_an_installed_library() {
    let dir = out_dir();
    let prefix = dir.join("prefix");
    let lib_dir = static_lib().parent().unwrap().to_path_buf();
    run(Command::new("bash").arg(repo().join("scripts/install.sh")).arg(&prefix).env("LUMPED_LIB_DIR", &lib_dir));
    assert!(prefix.join("lib/pkgconfig/lumped.pc").is_file() && prefix.join("include/lumped.hpp").is_file());
    // The pkg-config file works on its own too.
    let flags = run(Command::new("pkg-config").args(["--cflags", "--libs", "lumped"]).env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
    assert!(flags.contains("liblumped_ffi.a") && flags.contains("-I"), "{flags}");
    let build_dir = dir.join("cmake-build");
    run(Command::new("cmake")
        .arg("-S")
        .arg(repo().join("c_examples"))
        .arg("-B")
        .arg(&build_dir)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display())));
    run(Command::new("cmake").arg("--build").arg(&build_dir).arg("-j2"));
    for exe in ["track_sequence", "track_sequence_cpp", "visp_tracker", "opencv_pipeline"] {
        assert!(build_dir.join(exe).is_file(), "CMake did not build {exe}");
    }
    let out = run(Command::new(build_dir.join("track_sequence")).arg(data("psm_stationary_seed1")).arg("lumped").arg("300"));
    let (mm, _) = converged(&out);
    assert!(mm < 1.0, "{mm} mm");
}

/// `pkg-config --cflags --libs` of a system package, split into arguments.
fn pkg_config(name: &str) -> Vec<String> {
    let out = run(Command::new("pkg-config").args(["--cflags", "--libs", name]));
    out.split_whitespace().map(String::from).collect()
}

/// Compiles a C++17 client that also uses a system package, under ASan + UBSan.
fn build_with(source: &str, out: &Path, package: &str) {
    let o = Command::new("g++")
        .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"])
        .arg("-I")
        .arg(repo().join("include"))
        .arg(repo().join(source))
        .arg(static_lib())
        .args(pkg_config(package))
        .args(NATIVE_LIBS)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "g++ {source}:\n{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn visp_client_tracks_with_visp_types() {
    let exe = out_dir().join("visp_tracker");
    build_with("c_examples/visp_tracker.cpp", &exe, "visp");
    let robot = data("psm_stationary_seed1").parent().unwrap().join("../robots/psm_large_needle_driver.json");
    let out = run(Command::new(&exe).arg(robot).arg(data("psm_stationary_seed1")));
    let (mm, deg) = converged(&out);
    let (cal_mm, cal_deg) = calibration_only_mm_deg("psm_stationary_seed1");
    assert!(mm < cal_mm / 3.0 && deg < cal_deg / 2.0, "{mm} mm {deg} deg vs calibration only {cal_mm} mm {cal_deg} deg");
    assert!(out.contains("end effector at pixel"), "{out}");
}

#[test]
fn opencv_pipeline_detects_in_rendered_images_and_tracks() {
    let dir = out_dir();
    let exe = dir.join("opencv_pipeline");
    build_with("c_examples/opencv_pipeline.cpp", &exe, "opencv4");
    for stem in ["psm_stationary_seed1", "psm_stationary_seed2"] {
        let out = run(Command::new(&exe).arg(data(stem)).arg(&dir));
        // The detectors find markers in (nearly) every frame, edges in most.
        let frames: Vec<&str> = out.lines().filter(|l| l.contains(" markers ")).collect();
        assert_eq!(frames.len(), 140);
        let with_lines = frames.iter().filter(|l| !l.contains("lines 0/0")).count();
        assert!(with_lines > 20, "{stem}: lines found in only {with_lines} frames");
        let (mm, deg) = converged(&out);
        let (cal_mm, cal_deg) = calibration_only_mm_deg(stem);
        assert!(mm < cal_mm / 3.0 && deg < cal_deg / 2.0, "{stem}: {mm} mm {deg} deg vs calibration only {cal_mm} mm {cal_deg} deg");
        let png = std::fs::read(dir.join("overlay.png")).unwrap();
        assert!(png.len() > 1000 && png.starts_with(b"\x89PNG\r\n\x1a\n"));
    }
}

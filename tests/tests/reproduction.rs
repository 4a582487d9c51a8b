//! The paper's findings, on fewer trials than the main job's 50
//! (`lumped reproduce`), from the same code path:
//! - tracking the Lumped Error gives a lower converged end-effector
//!   orientation error than tracking All Unknowns, stationary camera and
//!   camera on the ECM (Fig. "pf_over_time_plots");
//! - under All Unknowns the non-identifiable parameters spread over
//!   millimetres and degrees across trials (Claim 1; Figs.
//!   "errors_when_tracking_everything_*") while the end effector is still tracked;
//! - on the Baxter-like arm, tracking the observable joint helps
//!   ("Tracking Lumped Error on Baxter").

use lumped_tests::median;
use lumped_tools::reproduce::{run, ScenarioResult, Settings, Trial};
use lumped_tools::sim::Scenario;
use std::sync::OnceLock;

const CALIBRATION: usize = 0;
const ALL_UNKNOWNS: usize = 1;
const LUMPED: usize = 2;
const LUMPED_JOINTS: usize = 3;

fn results() -> &'static [ScenarioResult] {
    static R: OnceLock<Vec<ScenarioResult>> = OnceLock::new();
    R.get_or_init(|| {
        let mut out = run(&Settings {
            trials: 10,
            scenarios: vec![Scenario::Stationary, Scenario::EyeInHand],
            progress: false,
            ..Settings::default()
        })
        .expect("da Vinci trials run");
        out.extend(
            run(&Settings { trials: 16, scenarios: vec![Scenario::Baxter], progress: false, ..Settings::default() })
                .expect("Baxter trials run"),
        );
        out
    })
}

fn scenario(s: Scenario) -> &'static ScenarioResult {
    results().iter().find(|r| r.scenario == s).unwrap()
}

fn converged(r: &ScenarioResult, config: usize, k: usize) -> Vec<f64> {
    r.trials[config].iter().map(|t: &Trial| if k == 0 { t.converged().0 } else { t.converged().1 }).collect()
}

#[test]
fn lumped_error_orientation_beats_all_unknowns_in_both_camera_cases() {
    for s in [Scenario::Stationary, Scenario::EyeInHand] {
        let r = scenario(s);
        let (le, au) = (median(converged(r, LUMPED, 1)), median(converged(r, ALL_UNKNOWNS, 1)));
        assert!(le < au, "{}: Lumped Error {le:.2} deg vs All Unknowns {au:.2} deg", s.name());
        // Paired over the same scenes: in most trials, not on average only.
        let wins = converged(r, LUMPED, 1).iter().zip(converged(r, ALL_UNKNOWNS, 1)).filter(|(a, b)| *a < b).count();
        assert!(wins * 10 >= 6 * r.trials[LUMPED].len(), "{}: Lumped Error better in {wins} trials", s.name());
    }
}

#[test]
fn all_unknowns_spreads_the_non_identifiable_parameters_while_tracking_the_tool() {
    for s in [Scenario::Stationary, Scenario::EyeInHand] {
        let r = scenario(s);
        let au = &r.trials[ALL_UNKNOWNS];
        let spread = |name: &str| -> f64 {
            let k = r.hidden.iter().position(|p| p.name == name).unwrap();
            let v: Vec<f64> = au.iter().map(|t| t.hidden[k]).collect();
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        // Across trials the tracked base error misses the true one by
        // millimetres and degrees, and so do the hidden joints.
        let base_mm = ["base x", "base y", "base z"].map(spread);
        let base_deg = ["base rot x", "base rot y", "base rot z"].map(spread);
        assert!(base_mm.iter().any(|&x| x > 3.0), "{}: base translation spread {base_mm:?} mm", s.name());
        assert!(base_deg.iter().any(|&x| x > 2.0), "{}: base rotation spread {base_deg:?} deg", s.name());
        assert!(spread("joint 3") > 2.0, "{}: insertion spread {} mm", s.name(), spread("joint 3"));
        // The end effector is still tracked: far better than calibration
        // alone, and far tighter than the parameters behind it.
        let (ee, cal) = (median(converged(r, ALL_UNKNOWNS, 0)), median(converged(r, CALIBRATION, 0)));
        assert!(ee < 0.7 * cal, "{}: All Unknowns {ee:.2} mm vs calibration only {cal:.2} mm", s.name());
        let max_base = base_mm.iter().cloned().fold(0.0, f64::max);
        assert!(ee < 0.7 * max_base, "{}: end effector {ee:.2} mm vs base spread {max_base:.2} mm", s.name());
    }
}

#[test]
fn tracking_the_observable_joint_helps_on_the_baxter_like_arm() {
    let r = scenario(Scenario::Baxter);
    let (lej, le) = (median(converged(r, LUMPED_JOINTS, 1)), median(converged(r, LUMPED, 1)));
    assert!(lej < le, "orientation: LE+J {lej:.3} deg vs LE {le:.3} deg");
    let joint = |c: usize| median(r.trials[c].iter().map(|t| t.observable[0]).collect());
    // Lumped Error takes joint 7's error as zero; tracking it must do better.
    assert!(joint(LUMPED_JOINTS) < 0.8 * joint(LUMPED), "joint 7: {:.3} vs {:.3} deg", joint(LUMPED_JOINTS), joint(LUMPED));
    let wins = converged(r, LUMPED_JOINTS, 1).iter().zip(converged(r, LUMPED, 1)).filter(|(a, b)| *a < b).count();
    assert!(wins * 3 >= 2 * r.trials[LUMPED].len(), "LE+J better in {wins} of {} trials", r.trials[LUMPED].len());
}

//! Unit checks of the host tools' small pieces, kept out of the library so
//! that `cargo test` does not compile the whole library a second time (with
//! every tracker it instantiates) just for them.

use lumped_tools::dvrk::{snap_half_pi, strip_comments, ToolName};
use lumped_tools::plot::{figure, quantile, ticks, Panel};
use serde_json::Value;

#[test]
fn comments_go_strings_stay() {
    let t = "{ // a\n \"u\": \"http://x\", /* b\n c */ \"v\": 1 }";
    let v: Value = serde_json::from_str(&strip_comments(t)).unwrap();
    assert_eq!(v["u"], "http://x");
    assert_eq!(v["v"], 1);
}

#[test]
#[allow(clippy::approx_constant)] // the dVRK's 4-decimal pi is the input here
fn only_near_half_pi_multiples_snap() {
    assert_eq!(snap_half_pi(1.5708), std::f64::consts::FRAC_PI_2);
    assert_eq!(snap_half_pi(-3.1416), -std::f64::consts::PI);
    assert_eq!(snap_half_pi(1.56), 1.56);
    assert_eq!(snap_half_pi(0.00005), 0.00005);
}

#[test]
fn tool_names_as_the_dvrk_writes_them() {
    let t = ToolName::parse("LARGE_NEEDLE_DRIVER:420006[12]").unwrap();
    assert_eq!((t.name.as_deref(), t.model.as_str(), t.version), (Some("LARGE_NEEDLE_DRIVER"), "420006", Some(12)));
    assert_eq!(ToolName::parse(":400006").unwrap().name, None);
    assert_eq!(ToolName::parse("X:1[3..7]").unwrap().version, Some(3));
    assert_eq!(ToolName::parse("X:1[..7]").unwrap().version, Some(7));
    assert_eq!(ToolName::parse("X:1[..]").unwrap().version, None);
    assert!(ToolName::parse("X:1[3").is_err());
    assert!(ToolName::parse("LARGE_NEEDLE_DRIVER").is_err());
    // A tool file's stem, as one of the dVRK's own arm files writes it (its
    // tool list does not find it either): refused, with the name it meant.
    assert!(ToolName::parse("5MM_NEEDLE_DRIVER_400117").unwrap_err().contains("(5MM_NEEDLE_DRIVER:400117?)"));
}

#[test]
fn quartiles_of_one_to_five() {
    let v = [1.0, 2.0, 3.0, 4.0, 5.0];
    assert_eq!((quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75)), (2.0, 3.0, 4.0));
}

#[test]
fn ticks_are_round_and_cover_the_range() {
    let t = ticks(0.0, 7.3);
    assert_eq!(t, vec![0.0, 2.0, 4.0, 6.0]);
    let t = ticks(-0.013, 0.021);
    assert!(t.iter().all(|x| (x * 1000.0).round() % 5.0 == 0.0), "{t:?}");
}

#[test]
fn figure_is_one_svg_document_with_a_box_per_group() {
    let svg = figure(&[Panel::Boxes {
        title: "a < b".into(),
        y_label: "mm".into(),
        groups: vec![("x".into(), 0, vec![1.0, 2.0, 3.0]), ("y".into(), 1, vec![2.0, 9.0])],
    }]);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<rect").count(), 4, "background, frame, two boxes");
    assert!(svg.contains("a &lt; b"));
}

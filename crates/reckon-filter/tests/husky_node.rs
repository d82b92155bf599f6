//! The node on robot_localization's own Husky recording (library level; the CLI test is in
//! crates/reckon/tests/fuse_husky.rs).

use reckon_filter::config::FilterConfig;
use reckon_filter::frames::transform_from_xyz_rpy;
use reckon_filter::{FilterKind, Node};
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let p = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    p.exists().then_some(p)
}

// 1.570796327 is the rounded π/2 of the issue's `--tf` argument, kept as given.
#[allow(clippy::approx_constant)]
fn run(config: &str, kind: FilterKind) -> Option<(Node, [f64; 3])> {
    let dir = data_dir()?;
    let rl = dir.join("robot_localization");
    let text = std::fs::read_to_string(rl.join(config)).unwrap();
    let cfg = FilterConfig::from_rl_yaml(&text).unwrap().config;
    let tf = transform_from_xyz_rpy(
        "base_link",
        "imu_link",
        [0.0, -0.3, 0.52],
        [1.570796327, 0.0, -1.570796327],
    );
    let mut node = Node::new(cfg, kind, &[tf]).unwrap();
    let bag = reckon_io::ros1bag::open(&rl.join("test1.bag")).unwrap();
    for r in bag.records() {
        node.process(&r.unwrap());
    }
    node.finish();
    let s = node.latest().unwrap().state;
    Some((node, [s[0], s[1], s[2]]))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn husky_ekf_ends_where_robot_localization_expects() {
    let Some((node, p)) = run("ekf_bag1.yaml", FilterKind::Ekf) else {
        eprintln!("skipped: data not found");
        return;
    };
    let expected = [-40.0454, -76.9988, -2.6974];
    let d = dist(p, expected);
    eprintln!(
        "EKF final {p:?}, {d:.4} m from rl's expectation; inputs {:?}",
        node.inputs()
    );
    assert!(d < 1.0452, "EKF final {p:?} is {d} m from {expected:?}");
}

#[test]
fn husky_ukf_ends_where_robot_localization_expects() {
    let Some((node, p)) = run("ukf_bag1.yaml", FilterKind::Ukf) else {
        eprintln!("skipped: data not found");
        return;
    };
    let expected = [-39.7333, -76.9820, -2.4427];
    let d = dist(p, expected);
    eprintln!(
        "UKF final {p:?}, {d:.4} m from rl's expectation; inputs {:?}",
        node.inputs()
    );
    assert!(d < 1.2910, "UKF final {p:?} is {d} m from {expected:?}");
}

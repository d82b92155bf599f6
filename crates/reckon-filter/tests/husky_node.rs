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

fn run(config: &str, kind: FilterKind) -> Option<(Node, [f64; 3])> {
    run_with(config, kind, |_| {}, false)
}

/// Runs the node on the Husky bag with `config` (edited by `edit`); `stamp_order` replays
/// the messages sorted by header stamp, each received at its stamp.
// 1.570796327 is the rounded π/2 of the issue's `--tf` argument, kept as given.
#[allow(clippy::approx_constant)]
fn run_with(
    config: &str,
    kind: FilterKind,
    edit: impl FnOnce(&mut FilterConfig),
    stamp_order: bool,
) -> Option<(Node, [f64; 3])> {
    let dir = data_dir()?;
    let rl = dir.join("robot_localization");
    let text = std::fs::read_to_string(rl.join(config)).unwrap();
    let mut cfg = FilterConfig::from_rl_yaml(&text).unwrap().config;
    edit(&mut cfg);
    let tf = transform_from_xyz_rpy(
        "base_link",
        "imu_link",
        [0.0, -0.3, 0.52],
        [1.570796327, 0.0, -1.570796327],
    );
    let mut node = Node::new(cfg, kind, &[tf]).unwrap();
    let bag = reckon_io::ros1bag::open(&rl.join("test1.bag")).unwrap();
    let mut records: Vec<_> = bag.records().map(|r| r.unwrap()).collect();
    if stamp_order {
        for r in &mut records {
            r.log_time_ns = r.stamp_ns();
        }
        records.sort_by_key(|r| r.log_time_ns);
    }
    for r in &records {
        node.process(r);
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

/// `smooth_lagged_data` (docs/robot_localization.md §6.4): the IMU on this bag is stamped ~26 ms before it is
/// received, so without smoothing hundreds of measurements are fused at a later filter time.
/// With it, none is: the filter goes back and fuses them in stamp order, and the end point
/// moves toward the one of a replay sorted by stamp (the reference's ~1 cm effect).
#[test]
fn smooth_lagged_data_fuses_late_imu_in_stamp_order() {
    let smooth = |c: &mut FilterConfig| {
        c.smooth_lagged_data = true;
        c.history_length = 1.0;
    };
    let Some((plain, p_plain)) = run("ekf_bag1.yaml", FilterKind::Ekf) else {
        eprintln!("skipped: data not found");
        return;
    };
    let (smoothed, p_smooth) = run_with("ekf_bag1.yaml", FilterKind::Ekf, smooth, false).unwrap();
    let (sorted, p_sorted) = run_with("ekf_bag1.yaml", FilterKind::Ekf, |_| {}, true).unwrap();
    let (d_plain, d_smooth) = (dist(p_plain, p_sorted), dist(p_smooth, p_sorted));
    eprintln!(
        "late: plain {}, smoothed {} ({} reverts), sorted {}; end point from the sorted \
         replay: plain {d_plain:.4} m, smoothed {d_smooth:.4} m",
        plain.late_measurements(),
        smoothed.late_measurements(),
        smoothed.reverts(),
        sorted.late_measurements()
    );
    assert!(plain.late_measurements() > 500);
    assert_eq!(smoothed.late_measurements(), 0);
    assert!(smoothed.reverts() > 100);
    assert!(d_smooth < d_plain);
    let expected = [-40.0454, -76.9988, -2.6974];
    assert!(dist(p_smooth, expected) < 1.0452);
}

//! Conformance: CMU Plaza 1 wheel + gyro dead reckoning vs RTK GPS (evo 1.38.1 numbers in
//! `expected.json`): APE without and with alignment (SE(3) and planar SE(2)), final error
//! 4.390 m = 0.236 % of the path, drift at 5/30/60/300 s, from the increments CSV integrated
//! from the first ground-truth pose.

mod common;

use common::{assert_close, data_dir, json, read};
use reckon_eval::metrics::ape_errors;
use reckon_eval::parse::{parse_increments_csv, parse_tum};
use reckon_eval::{
    Alignment, AssociationOptions, DriftSample, DriftStart, EvalOptions, Trajectory, align,
    associated, drift::drift_matched, evaluate, integrate_increments, stats,
};

fn check_stats(case: &str, exp: &serde_json::Value, values: &[f64], rel: f64, abs: f64) {
    let s = stats(values).unwrap();
    assert_eq!(s.n as u64, exp["n_values"].as_u64().unwrap(), "{case}: n");
    for (k, v) in [
        ("rmse", s.rmse),
        ("mean", s.mean),
        ("median", s.median),
        ("std", s.std),
        ("min", s.min),
        ("max", s.max),
        ("sse", s.sse),
    ] {
        let want = exp["stats"][k].as_f64().unwrap();
        if abs > 0.0 && (v - want).abs() <= abs {
            continue;
        }
        assert_close(&format!("{case}.{k}"), v, want, rel);
    }
}

/// All numbers of the `dr_from_gt_start` evaluation, for an estimate `est`; `rel` for the
/// large values, `abs` (m) for values that are small compared with the input precision.
fn check_all(
    label: &str,
    est: &Trajectory,
    truth: &Trajectory,
    ev: &serde_json::Value,
    rel: f64,
    abs: f64,
) {
    let opts = AssociationOptions::default();
    let (est_m, truth_m) = associated(est, truth, &opts);
    assert_eq!(
        est_m.len() as u64,
        ev["association"]["matched_pairs"].as_u64().unwrap()
    );

    let none = ape_errors(&est_m, &truth_m, reckon_eval::PoseRelation::Trans).unwrap();
    check_stats(
        &format!("{label} ape none"),
        &ev["ape_trans_no_align"],
        &none,
        rel,
        abs,
    );

    let se3 = align::alignment_for(&est_m, &truth_m, Alignment::Se3).unwrap();
    let e = ape_errors(
        &se3.apply_to(&est_m),
        &truth_m,
        reckon_eval::PoseRelation::Trans,
    )
    .unwrap();
    check_stats(
        &format!("{label} ape se3"),
        &ev["ape_trans_se3_align"],
        &e,
        rel,
        abs,
    );
    let m = &ev["ape_trans_se3_align"]["alignment_transformation_sim3"];
    for r in 0..3 {
        for k in 0..4 {
            let want = m[r][k].as_f64().unwrap();
            assert!(
                (se3.matrix()[(r, k)] - want).abs() < 1e-9,
                "{label}: se3[{r}][{k}]"
            );
        }
    }

    // Planar SE(2) gives the same as SE(3) on z = 0 data (the cross-check in expected.json).
    let se2 = align::alignment_for(&est_m, &truth_m, Alignment::Se2).unwrap();
    let e2 = ape_errors(
        &se2.apply_to(&est_m),
        &truth_m,
        reckon_eval::PoseRelation::Trans,
    )
    .unwrap();
    let s2 = stats(&e2).unwrap();
    let cc = &ev["se2_alignment_crosscheck"];
    assert_close(
        &format!("{label} se2 rmse"),
        s2.rmse,
        cc["rmse"].as_f64().unwrap(),
        rel,
    );
    assert_close(
        &format!("{label} se2 mean"),
        s2.mean,
        cc["mean"].as_f64().unwrap(),
        rel,
    );
    assert_close(
        &format!("{label} se2 max"),
        s2.max,
        cc["max"].as_f64().unwrap(),
        rel,
    );
    let yaw = se2.rotation[(1, 0)].atan2(se2.rotation[(0, 0)]);
    assert_close(
        &format!("{label} se2 yaw"),
        yaw,
        cc["yaw_rad"].as_f64().unwrap(),
        rel,
    );
    assert_close(
        &format!("{label} se3 yaw"),
        se3.rotation[(1, 0)].atan2(se3.rotation[(0, 0)]),
        ev["ape_trans_se3_align"]["alignment_yaw_rad"]
            .as_f64()
            .unwrap(),
        rel,
    );

    // Final error and its share of the path; the path length of the whole truth.
    let metrics = evaluate(
        est,
        truth,
        &EvalOptions {
            drift_times_s: vec![5.0, 30.0, 60.0, 300.0],
            ..Default::default()
        },
    )
    .unwrap();
    let fe = &ev["final_position_error"];
    assert_close(
        &format!("{label} final error"),
        metrics.final_error_m,
        fe["error_m"].as_f64().unwrap(),
        rel,
    );
    assert_close(
        &format!("{label} final %"),
        metrics.final_error_pct.unwrap(),
        fe["percent_of_gt_path_length"].as_f64().unwrap(),
        rel,
    );
    assert!((metrics.final_error_m - 4.390).abs() < 5e-4);
    assert!((metrics.final_error_pct.unwrap() - 0.236).abs() < 5e-4);

    // Drift from the start, and from the start of motion (48.23 s in), three samplings.
    let t0 = truth_m.stamps[0];
    let motion = 48.23388886451721;
    for (key, start) in [
        ("drift_no_alignment", 0.0),
        ("drift_no_alignment_after_motion_start", motion),
    ] {
        let times = [5.0, 30.0, 60.0, 300.0];
        let at = drift_matched(&est_m, &truth_m, t0 + start, &times, DriftSample::AtOrAfter);
        let interp = drift_matched(
            &est_m,
            &truth_m,
            t0 + start,
            &times,
            DriftSample::Interpolated,
        );
        for (i, t) in times.iter().enumerate() {
            let e = &ev[key][format!("{t}s")];
            let want = e["first_pose_at_or_after"]["position_error_m"]
                .as_f64()
                .unwrap();
            let got = at[i].unwrap();
            if (got - want).abs() > abs {
                assert_close(&format!("{label} {key} {t}s"), got, want, rel);
            }
            let want_i = e["interpolated_at_exact_time_m"].as_f64().unwrap();
            let got_i = interp[i].unwrap();
            if (got_i - want_i).abs() > abs {
                assert_close(
                    &format!("{label} {key} {t}s interpolated"),
                    got_i,
                    want_i,
                    rel,
                );
            }
        }
        if start == 0.0 {
            for (i, t) in times.iter().enumerate() {
                let want = ev[key][format!("{t}s")]["first_pose_at_or_after"]["position_error_m"]
                    .as_f64()
                    .unwrap();
                let got = metrics.drift_m.get(*t).unwrap().unwrap();
                assert!(
                    (got - at[i].unwrap()).abs() == 0.0
                        && (got - want).abs() <= abs.max(rel * want)
                );
            }
        }
        // The same through evaluate's DriftStart::Elapsed.
        let m = evaluate(
            est,
            truth,
            &EvalOptions {
                drift_times_s: times.to_vec(),
                dr_start: DriftStart::Elapsed(start),
                ..Default::default()
            },
        )
        .unwrap();
        for (i, t) in times.iter().enumerate() {
            assert_eq!(m.drift_m.get(*t).unwrap(), at[i]);
        }
    }
}

#[test]
fn evo_numbers_from_the_stored_tum_estimate() {
    let Some(dir) = data_dir("plaza1") else {
        return;
    };
    let exp = json(&dir, "expected.json");
    let seq = &exp["sequences"]["plaza1"];
    let ev = &seq["evaluation"]["dr_from_gt_start"];
    let truth = parse_tum(&read(&dir, "plaza1_gt.tum")).unwrap();
    let est = parse_tum(&read(&dir, "plaza1_dr_from_gt_start.tum")).unwrap();
    assert_close(
        "gt path length",
        truth.path_length(),
        seq["gt_path_length_m"].as_f64().unwrap(),
        1e-9,
    );
    assert_close(
        "gt duration",
        truth.duration(),
        seq["gt_duration_s"].as_f64().unwrap(),
        1e-9,
    );
    // The same input evo read: every number to 1e-9 relative.
    check_all("tum", &est, &truth, ev, 1e-9, 0.0);
}

#[test]
fn integrating_the_increments_reproduces_the_estimate_and_its_numbers() {
    let Some(dir) = data_dir("plaza1") else {
        return;
    };
    let exp = json(&dir, "expected.json");
    let seq = &exp["sequences"]["plaza1"];
    let ev = &seq["evaluation"]["dr_from_gt_start"];
    let truth = parse_tum(&read(&dir, "plaza1_gt.tum")).unwrap();
    let stored = parse_tum(&read(&dir, "plaza1_dr_from_gt_start.tum")).unwrap();
    let incs = parse_increments_csv(&read(&dir, "plaza1_dr_increments.csv")).unwrap();
    assert!(incs.repeated_lines.is_empty(), "{:?}", incs.repeated_lines);
    let incs = incs.steps;
    assert_eq!(incs.len() as u64, seq["rows"]["DR"].as_u64().unwrap());
    let sum_d: f64 = incs.iter().map(|i| i.delta_distance_m).sum();
    assert_close(
        "DR distance",
        sum_d,
        seq["DR_sum_distance_m"].as_f64().unwrap(),
        1e-12,
    );

    let est = integrate_increments(truth.stamps[0], &truth.poses[0], &incs);
    assert_eq!(est.len(), stored.len());
    // The stored file prints positions with 9 decimals: agreement to its rounding.
    let worst = est
        .poses
        .iter()
        .zip(&stored.poses)
        .map(|(a, b)| (a.translation.vector - b.translation.vector).abs().max())
        .fold(0.0, f64::max);
    assert!(worst <= 5.1e-10, "integrated vs stored: {worst:e} m");
    let worst_t = est
        .stamps
        .iter()
        .zip(&stored.stamps)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst_t <= 5.1e-10, "stamps differ by {worst_t:e} s");
    // Metrics agree with evo's to 1e-9 relative, or within 2e-9 m where the value is so small
    // that the stored file's rounding (≤ 5e-10 m a coordinate) dominates.
    check_all("integrated", &est, &truth, ev, 1e-9, 2e-9);
}

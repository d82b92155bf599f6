//! Conformance: evo 1.38.1 on TUM RGB-D fr2/desk (ORB-SLAM vs motion capture). Every number
//! of `expected.json` (seven option sets, all statistics, pair count, alignment) to 1e-9
//! relative.

mod common;

use common::{assert_close, data_dir, json, read};
use reckon_eval::metrics::{ape_errors, rpe_errors};
use reckon_eval::parse::parse_tum;
use reckon_eval::{
    Alignment, AssociationOptions, DeltaUnit, EvalOptions, PoseRelation, RpeOptions, align,
    associate, associated, evaluate, stats,
};

const REL: f64 = 1e-9;

fn check_stats(case: &str, exp: &serde_json::Value, values: &[f64]) {
    let s = stats(values).unwrap();
    assert_eq!(s.n as u64, exp["n_values"].as_u64().unwrap(), "{case}: n");
    let e = &exp["stats"];
    for (k, v) in [
        ("rmse", s.rmse),
        ("mean", s.mean),
        ("median", s.median),
        ("std", s.std),
        ("min", s.min),
        ("max", s.max),
        ("sse", s.sse),
    ] {
        assert_close(&format!("{case}.{k}"), v, e[k].as_f64().unwrap(), REL);
    }
}

#[test]
fn reproduces_evo_on_fr2_desk() {
    let Some(dir) = data_dir("tum-fr2-desk") else {
        return;
    };
    let exp = json(&dir, "expected.json");
    let truth = parse_tum(&read(&dir, "fr2_desk_groundtruth.txt")).unwrap();
    let est = parse_tum(&read(&dir, "fr2_desk_ORB.txt")).unwrap();
    assert_eq!(
        truth.len() as u64,
        exp["files"]["groundtruth"]["poses"].as_u64().unwrap()
    );
    assert_eq!(
        est.len() as u64,
        exp["files"]["estimate"]["poses"].as_u64().unwrap()
    );

    // Association.
    let asc = &exp["association"];
    let a = associate::associate(&est.stamps, &truth.stamps, &AssociationOptions::default());
    assert_eq!(a.len() as u64, asc["matched_pairs"].as_u64().unwrap());
    let mut unique = a.truth.clone();
    unique.dedup();
    assert_eq!(
        unique.len() as u64,
        asc["unique_gt_indices_used"].as_u64().unwrap()
    );
    let dts: Vec<f64> = a
        .est
        .iter()
        .zip(&a.truth)
        .map(|(&i, &j)| (truth.stamps[j] - est.stamps[i]).abs())
        .collect();
    let max_dt = dts.iter().cloned().fold(0.0, f64::max);
    assert_close(
        "max_abs_dt",
        max_dt,
        asc["max_abs_dt_s"].as_f64().unwrap(),
        REL,
    );
    let mean_dt = dts.iter().sum::<f64>() / dts.len() as f64;
    assert_close(
        "mean_abs_dt",
        mean_dt,
        asc["mean_abs_dt_s"].as_f64().unwrap(),
        REL,
    );
    let (est_m, truth_m) = associated(&est, &truth, &AssociationOptions::default());
    assert_close(
        "matched_gt_path_length",
        truth_m.path_length(),
        asc["matched_gt_path_length_m"].as_f64().unwrap(),
        REL,
    );
    assert_close(
        "matched_est_path_length",
        est_m.path_length(),
        asc["matched_est_path_length_m"].as_f64().unwrap(),
        REL,
    );

    let cases = &exp["cases"];
    // APE cases a–d.
    for (case, kind, relation) in [
        ("a_ape_trans_no_align", Alignment::None, PoseRelation::Trans),
        ("b_ape_trans_se3_align", Alignment::Se3, PoseRelation::Trans),
        (
            "c_ape_trans_sim3_align",
            Alignment::Sim3,
            PoseRelation::Trans,
        ),
        (
            "d_ape_angle_deg_se3_align",
            Alignment::Se3,
            PoseRelation::AngleDeg,
        ),
    ] {
        let c = &cases[case];
        let sim = align::alignment_for(&est_m, &truth_m, kind).unwrap();
        let aligned = sim.apply_to(&est_m);
        check_stats(case, c, &ape_errors(&aligned, &truth_m, relation).unwrap());
        if let Some(m) = c.get("alignment_transformation_sim3") {
            let got = sim.matrix();
            for r in 0..4 {
                for k in 0..4 {
                    let want = m[r][k].as_f64().unwrap();
                    // Entries are O(1): compare absolutely at 1e-9.
                    assert!(
                        (got[(r, k)] - want).abs() <= 1e-9,
                        "{case}: alignment[{r}][{k}] = {} want {want}",
                        got[(r, k)]
                    );
                }
            }
            assert_close(
                &format!("{case}.scale"),
                sim.scale,
                c["alignment_scale"].as_f64().unwrap(),
                REL,
            );
        }
        // The same through `evaluate`.
        let o = EvalOptions {
            align: kind,
            relation,
            ..Default::default()
        };
        let m = evaluate(&est, &truth, &o).unwrap();
        assert_eq!(m.pairs, 2174);
        assert_close(
            &format!("{case} evaluate rmse"),
            m.ape.stats.rmse,
            c["stats"]["rmse"].as_f64().unwrap(),
            REL,
        );
    }
    // RPE cases e–g (no alignment).
    for (case, relation, delta, unit) in [
        (
            "e_rpe_trans_delta_1_frame",
            PoseRelation::Trans,
            1.0,
            DeltaUnit::Frames,
        ),
        (
            "f_rpe_trans_delta_1_m",
            PoseRelation::Trans,
            1.0,
            DeltaUnit::Meters,
        ),
        (
            "g_rpe_angle_deg_delta_1_frame",
            PoseRelation::AngleDeg,
            1.0,
            DeltaUnit::Frames,
        ),
    ] {
        let c = &cases[case];
        let opts = RpeOptions {
            delta,
            unit,
            ..Default::default()
        };
        check_stats(
            case,
            c,
            &rpe_errors(&est_m, &truth_m, relation, &opts).unwrap(),
        );
        let o = EvalOptions {
            relation,
            rpe: opts,
            ..Default::default()
        };
        let m = evaluate(&est, &truth, &o).unwrap();
        let rpe = m.rpe.unwrap();
        assert_eq!(rpe.stats.n as u64, c["n_values"].as_u64().unwrap());
        assert_close(
            &format!("{case} evaluate median"),
            rpe.stats.median,
            c["stats"]["median"].as_f64().unwrap(),
            REL,
        );
    }
}

/// All pairs at an angular delta: the tree search gives the pairs (and so the statistics, bit
/// for bit) of the exhaustive test of every pair, on the real fr2/desk ground truth (20,957
/// poses, hand-held: the camera turns about every axis).
#[test]
fn issue34_all_pairs_at_an_angle_equal_the_exhaustive_search_on_fr2_desk() {
    let Some(dir) = data_dir("tum-fr2-desk") else {
        return;
    };
    let truth = parse_tum(&read(&dir, "fr2_desk_groundtruth.txt")).unwrap();
    let est = parse_tum(&read(&dir, "fr2_desk_ORB.txt")).unwrap();
    let (e, t) = associated(&est, &truth, &AssociationOptions::default());
    for (delta, unit) in [(5.0, DeltaUnit::Degrees), (0.5, DeltaUnit::Radians)] {
        let o = RpeOptions {
            delta,
            unit,
            all_pairs: true,
            rel_tol: 0.1,
        };
        let (lo, hi) = (delta * 0.9, delta * 1.1);
        let mut want = Vec::new();
        for i in 0..e.len() - 1 {
            for j in i + 1..e.len() {
                let a = reckon_eval::metrics::delta_step(unit, &e.poses[i], &e.poses[j]).unwrap();
                if lo <= a && a <= hi {
                    want.push(reckon_eval::metrics::rpe_error(
                        (&e.poses[i], &e.poses[j]),
                        (&t.poses[i], &t.poses[j]),
                        PoseRelation::Trans,
                    ));
                }
            }
        }
        let got = rpe_errors(&e, &t, PoseRelation::Trans, &o).unwrap();
        assert!(want.len() > 10_000, "{delta}: {} pairs", want.len());
        assert_eq!(got.len(), want.len(), "{delta} {unit:?}");
        assert_eq!(stats(&got), stats(&want), "{delta} {unit:?}");
    }
}

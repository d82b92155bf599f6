//! `reckon twin`: on a simulated recording whose scenario is known, the twin recovers the
//! generating numbers; on the Kingston car drive (skipped, saying so, when `RECKON_TEST_DATA`
//! is unset and `../../../shared/data` is absent) the twin's route, gyro bias, speed scale and
//! GNSS error agree with what the data says independently.

use reckon_core::msg::{Message, topics};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data(name: &str) -> Option<PathBuf> {
    let base = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let d = base.join(name);
    if d.exists() {
        Some(d)
    } else {
        eprintln!("skipped: {} not found (set RECKON_TEST_DATA)", d.display());
        None
    }
}

fn reckon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn estimate(j: &serde_json::Value, key: &str) -> f64 {
    j["estimates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["key"] == key)
        .unwrap_or_else(|| panic!("no estimate {key}: {j}"))["value"]
        .as_f64()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-twin-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A drive with known sensors: 200 s with a 120 s initial rest, a speed-only bus at 5 Hz with
/// 50 ms latency, a gyro of density 2e-4 rad/s/√Hz and a fixed z bias of 3e-4 rad/s.
const KNOWN: &str = r#"
name = "known"
duration_s = 260.0
[route]
waypoints = [[0.0, 0.0, 6.0], [200.0, 0.0, 6.0], [260.0, 60.0, 6.0], [260.0, 300.0, 6.0]]
stops = [{ waypoint = 0, duration_s = 120.0 }]
max_lateral_accel_mps2 = 2.0
[vehicle]
max_accel_mps2 = 1.5
[imu]
profile = "tactical"
rate_hz = 50.0
gyro_noise_density = 2e-4
gyro_turn_on_bias = 0.0
gyro_bias_rps = [0.0, 0.0, 3e-4]
latency_s = 0.02
[encoders]
enabled = false
[steering]
enabled = false
[vehicle_bus]
rate_hz = 5.0
speed_scale_error = -0.01
speed_noise_mps = 0.05
latency_s = 0.05
[gnss]
rate_hz = 2.0
noise_m = 1.0
"#;

/// Writes `scenario` as `d/NAME.toml`, simulates it with `seed` to `d/NAME.mcap` and runs
/// `reckon twin --json` on it (truth and GNSS the simulator's topics): the JSON and the
/// written twin's path.
fn simulate_and_twin(
    d: &Path,
    name: &str,
    scenario: &str,
    seed: u64,
) -> (serde_json::Value, PathBuf) {
    let sc = d.join(format!("{name}.toml"));
    std::fs::write(&sc, scenario).unwrap();
    let rec = d.join(format!("{name}.mcap"));
    ok(&reckon(&[
        "simulate",
        "--scenario",
        sc.to_str().unwrap(),
        "--seed",
        &seed.to_string(),
        "-o",
        rec.to_str().unwrap(),
    ]));
    let out = d.join("twin.toml");
    let j = serde_json::from_str(&ok(&reckon(&[
        "twin",
        rec.to_str().unwrap(),
        "--truth-topic",
        topics::TRUTH,
        "--gnss-topic",
        topics::GPS,
        "-o",
        out.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    (j, out)
}

#[test]
fn issue32_twin_recovers_the_generating_numbers_of_a_simulated_drive() {
    let d = tmp("known");
    let (j, out) = simulate_and_twin(&d, "known", KNOWN, 7);
    // rates exactly
    assert_eq!(estimate(&j, "imu.rate_hz"), 50.0);
    assert_eq!(estimate(&j, "vehicle_bus.rate_hz"), 5.0);
    assert_eq!(estimate(&j, "gnss.rate_hz"), 2.0);
    // latencies within 5 ms
    assert!((estimate(&j, "imu.latency_s") - 0.02).abs() < 0.005, "{j}");
    assert!(
        (estimate(&j, "vehicle_bus.latency_s") - 0.05).abs() < 0.005,
        "{j}"
    );
    // gyro noise density and bias within 20 % (tactical turn-on bias σ 4.85e-6 rad/s and the
    // bias instability 1.2e-6 rad/s are small beside 3e-4)
    let n = estimate(&j, "imu.gyro_noise_density");
    assert!((n / 2e-4 - 1.0).abs() < 0.2, "density {n}");
    let b = estimate(&j, "imu.gyro_bias_rps[2]");
    assert!((b / 3e-4 - 1.0).abs() < 0.2, "bias {b}");
    // the speed's scale error against the truth, and its noise
    let s = estimate(&j, "vehicle_bus.speed_scale_error");
    assert!((s + 0.01).abs() < 0.003, "scale error {s}");
    let sn = estimate(&j, "vehicle_bus.speed_noise_mps");
    // the residual against the reference speed holds the bus noise (0.05 m/s) and the reference
    // speed's own error (differenced truth positions) and the bus's quantisation, so it reads
    // high: at least the bus noise, at most 1.5 times it (0.068 m/s measured)
    assert!((0.045..=0.075).contains(&sn), "speed noise {sn}");
    // GNSS σ per axis
    let g = estimate(&j, "gnss.noise_m");
    assert!((g - 1.0).abs() < 0.2, "gnss noise {g}");
    // the written twin is a scenario the simulator runs; its fixes report one σ, so it has
    // no reported-σ model
    let twin = reckon_sim::load_scenario(out.to_str().unwrap()).unwrap();
    assert_eq!(twin.imu.rate_hz, 50.0);
    assert!(twin.gnss.as_ref().unwrap().reported_sigma.is_none());
    assert!(twin.vehicle_bus.is_some());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn issue32_twin_recovers_a_known_reported_sigma_model() {
    // the drive above for 600 s with 5 Hz fixes whose reported σ is 1.5·e^(0.4 u), u a unit
    // Gauss–Markov process of 3 s, and whose error per axis has σ 1.0·(σ / 1.5)^1: the twin
    // reads the median, the spread and the correlation time of ln σ back from the fixes'
    // covariance, and the exponent and the error σ at the median from their error against
    // the truth
    let d = tmp("reported");
    let text = KNOWN
        .replace("duration_s = 260.0", "duration_s = 600.0")
        .replace(
            "rate_hz = 2.0\nnoise_m = 1.0",
            "rate_hz = 5.0\nnoise_m = 1.0\n[gnss.reported_sigma]\nmedian_m = 1.5\n\
             log_spread = 0.4\ncorrelation_s = 3.0",
        );
    assert!(text.contains("[gnss.reported_sigma]"));
    let (j, out) = simulate_and_twin(&d, "reported", &text, 7);
    // 3000 fixes, ρ = e^(−0.2/3) = 0.936: n_eff = n(1 − ρ)/(1 + ρ) ≈ 100, so the spread's
    // standard error is 0.4/√200 = 7 % and the median's e^(0.4/10) − 1 = 4 %
    let m = estimate(&j, "gnss.reported_sigma.median_m");
    assert!((m / 1.5 - 1.0).abs() < 0.1, "median {m}");
    let s = estimate(&j, "gnss.reported_sigma.log_spread");
    assert!((s / 0.4 - 1.0).abs() < 0.2, "spread {s}");
    let tc = estimate(&j, "gnss.reported_sigma.correlation_s");
    assert!((tc / 3.0 - 1.0).abs() < 0.25, "correlation time {tc}");
    let b = estimate(&j, "gnss.reported_sigma.error_exponent");
    assert!((b - 1.0).abs() < 0.25, "exponent {b}");
    let g = estimate(&j, "gnss.noise_m");
    assert!((g - 1.0).abs() < 0.2, "error σ at the median {g}");
    // the written twin carries the model
    let twin = reckon_sim::load_scenario(out.to_str().unwrap()).unwrap();
    let r = twin
        .gnss
        .unwrap()
        .reported_sigma
        .expect("[gnss.reported_sigma]");
    assert!((r.median_m - m).abs() < 1e-3 && (r.log_spread - s).abs() < 1e-3);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn issue32_twin_recovers_the_sigma_its_outliers_report() {
    // the drive above with bursts of 30 m outliers (1 % of the clean fixes start one, 1 s
    // long) that report 4 times the σ of the fixes around them: the twin reads the ratio of
    // the outliers' reported σ to the inliers' (geometric means) back. Each of the ~150
    // outliers' σ carries the lognormal spread 0.4: their mean ln σ has a standard error of
    // about 0.4/√(150/10) (consecutive fixes of a burst share their σ) = 0.1, 10 %
    let d = tmp("outlier_sigma");
    let text = KNOWN
        .replace("duration_s = 260.0", "duration_s = 600.0")
        .replace(
            "rate_hz = 2.0\nnoise_m = 1.0",
            "rate_hz = 5.0\nnoise_m = 1.0\n[gnss.reported_sigma]\nmedian_m = 1.5\n\
             log_spread = 0.4\ncorrelation_s = 3.0\n[gnss.outliers]\nburst_probability = 0.01\n\
             burst_length_s = 1.0\nsigma_m = 30.0\nreported_sigma_scale = 4.0",
        );
    assert!(text.contains("[gnss.outliers]"));
    let (j, out) = simulate_and_twin(&d, "outlier_sigma", &text, 11);
    let k = estimate(&j, "gnss.outliers.reported_sigma_scale");
    assert!((k / 4.0 - 1.0).abs() < 0.25, "outliers' σ ratio {k}");
    let twin = reckon_sim::load_scenario(out.to_str().unwrap()).unwrap();
    let o = twin.gnss.unwrap().outliers.expect("[gnss.outliers]");
    assert!((o.reported_sigma_scale.expect("written") - k).abs() < 1e-3);
    // without the scale the outliers report the σ around them: a ratio near 1
    let plain = text.replace("\nreported_sigma_scale = 4.0", "");
    let (j, _) = simulate_and_twin(&d, "outlier_sigma_1", &plain, 11);
    let k1 = estimate(&j, "gnss.outliers.reported_sigma_scale");
    assert!(
        (k1 - 1.0).abs() < 0.25,
        "outliers' σ ratio without a scale {k1}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn issue32_twin_recovers_a_change_chain_of_the_reported_sigma() {
    // the drive above with 5 Hz fixes whose solution changes with probability 0.2 after a fix
    // without a change and 0.6 after one (ln σ steps with e^(−0.2/3) = 0.936 at each change,
    // the error is drawn anew, independent, at each): the twin counts the changes of the
    // moving fixes' σ and reads the chain, ln σ's correlation across a change and the
    // error's (none) back
    let d = tmp("chain");
    let text = KNOWN
        .replace("duration_s = 260.0", "duration_s = 600.0")
        .replace(
            "[260.0, 300.0, 6.0]]",
            "[260.0, 300.0, 6.0], [260.0, 1400.0, 6.0], [200.0, 1460.0, 6.0], [-800.0, 1460.0, 6.0]]",
        )
        .replace(
            "rate_hz = 2.0\nnoise_m = 1.0",
            "rate_hz = 5.0\nnoise_m = 1.0\n[gnss.reported_sigma]\nmedian_m = 1.5\n\
             log_spread = 0.4\ncorrelation_s = 3.0\nchange_probability = 0.2\n\
             change_repeat_probability = 0.6",
        );
    assert!(text.contains("change_repeat_probability") && text.contains("-800.0"));
    let (j, out) = simulate_and_twin(&d, "chain", &text, 11);
    // ≈ 2200 moving pairs, a third of them changes: the standard error of P(change | none)
    // is √(0.2·0.8/1450) = 0.011, of P(change | change) √(0.6·0.4/730) = 0.018
    let b = estimate(&j, "gnss.reported_sigma.change_probability");
    assert!((b - 0.2).abs() < 0.05, "change probability {b}");
    let a = estimate(&j, "gnss.reported_sigma.change_repeat_probability");
    assert!((a - 0.6).abs() < 0.08, "repeat probability {a}");
    // ln σ across a change: ρ = 0.936 over ≈ 730 changes, T = −0.2 / ln ρ = 3 s
    let tc = estimate(&j, "gnss.reported_sigma.correlation_s");
    assert!((tc / 3.0 - 1.0).abs() < 0.35, "ln σ correlation time {tc}");
    // the error is independent across a change: a correlation time far below one period
    let te = estimate(&j, "gnss.correlation_s");
    assert!(te < 0.1, "error correlation time {te}");
    let m = estimate(&j, "gnss.reported_sigma.median_m");
    assert!((m / 1.5 - 1.0).abs() < 0.15, "median {m}");
    let twin = reckon_sim::load_scenario(out.to_str().unwrap()).unwrap();
    let r = twin
        .gnss
        .unwrap()
        .reported_sigma
        .expect("[gnss.reported_sigma]");
    assert!((r.change_probability.unwrap() - b).abs() < 1e-3);
    assert!((r.change_repeat_probability.unwrap() - a).abs() < 1e-3);
    let _ = std::fs::remove_dir_all(&d);
}

/// (stamp s, x, y) of a TUM file.
fn tum_xy(path: &Path) -> Vec<(f64, f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (v[0], v[1], v[2])
        })
        .collect()
}

/// Rows of a CSV of the recording folder (after the two comment lines and the header).
fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(3)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn issue32_kingston_twin_follows_the_reference_and_matches_the_data() {
    let Some(k) = data("kingston2008") else {
        return;
    };
    let d = tmp("kingston");
    let out = d.join("k.toml");
    let clock = std::time::Instant::now();
    let j: serde_json::Value = serde_json::from_str(&ok(&reckon(&[
        "twin",
        k.join("recording").to_str().unwrap(),
        "--gnss-topic",
        "/gps/fix",
        "--truth",
        k.join("reference.tum").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    let wall = clock.elapsed().as_secs_f64();
    assert!(wall <= 30.0, "twin took {wall:.1} s");
    // gyro bias: the mean z rate over the first 500 s (the car stands ~528 s), from the CSV
    let imu = csv_rows(&k.join("recording/imu.csv"));
    let t0: f64 = imu[0][0].parse().unwrap();
    let z: Vec<f64> = imu
        .iter()
        .filter(|r| r[0].parse::<f64>().unwrap() < t0 + 500.0)
        .map(|r| r[4].parse().unwrap())
        .collect();
    let rest_mean = z.iter().sum::<f64>() / z.len() as f64;
    let b = estimate(&j, "imu.gyro_bias_rps[2]");
    assert!(
        (b / rest_mean - 1.0).abs() < 0.10,
        "bias {b} vs rest mean {rest_mean}"
    );
    // the gyro bias's wander: one rest's Allan deviation still falls at 50 s (a random walk
    // of at most 4.1e-6 rad/s/√s); the rests over the hour (the first from 1 s, the last
    // ending near 3531 s) bound it at spread·√(6/T), T their span: rw/spread = √(6/3530)
    let rw = estimate(&j, "imu.gyro_random_walk");
    let spread = estimate(&j, "imu.gyro_turn_on_bias");
    assert!(
        ((rw / spread) / (6.0f64 / 3530.0).sqrt() - 1.0).abs() < 0.02,
        "random walk {rw} against the rests' spread {spread}"
    );
    assert!(rw < 1e-6, "random walk {rw}");
    // OBD speed scale: the integrated speed over the reference's path length
    let reference = tum_xy(&k.join("reference.tum"));
    let path: f64 = reference
        .windows(2)
        .map(|w| ((w[1].1 - w[0].1).powi(2) + (w[1].2 - w[0].2).powi(2)).sqrt())
        .sum();
    let wheel = csv_rows(&k.join("recording/odometry__wheel.csv"));
    let mut dist = 0.0;
    for w in wheel.windows(2) {
        let (ta, tb): (f64, f64) = (w[0][0].parse().unwrap(), w[1][0].parse().unwrap());
        let (va, vb): (f64, f64) = (w[0][3].parse().unwrap(), w[1][3].parse().unwrap());
        dist += 0.5 * (va + vb) * (tb - ta);
    }
    let ratio = dist / path - 1.0;
    let s = estimate(&j, "vehicle_bus.speed_scale_error");
    assert!(
        (s - ratio).abs() < 0.003,
        "scale error {s} vs path-length ratio − 1 = {ratio}"
    );
    // GNSS: the README's 4.8 m RMS of the fixes against the reference
    let rms = j["gnss"]["rms_m"].as_f64().unwrap();
    assert!((rms / 4.8 - 1.0).abs() < 0.05, "fixes' RMS {rms}");
    // drive the twin: its truth follows the reference's path, its GNSS errs as the fixes do
    let sc = reckon_sim::load_scenario(out.to_str().unwrap()).unwrap();
    let sim = reckon_sim::simulate(&sc, 1);
    // the twin drives in the drive's start frame: the reference moved into it (a point p is
    // R(−yaw0)·(p − (x0, y0)) there)
    let f = &j["start_frame"];
    let (x0, y0, yaw0) = (
        f["x_m"].as_f64().unwrap(),
        f["y_m"].as_f64().unwrap(),
        f["yaw_rad"].as_f64().unwrap(),
    );
    let (s0, c0) = yaw0.sin_cos();
    let line: Vec<[f64; 2]> = reference
        .iter()
        .map(|r| {
            let (dx, dy) = (r.1 - x0, r.2 - y0);
            [c0 * dx + s0 * dy, -s0 * dx + c0 * dy]
        })
        .collect();
    let mut truth = std::collections::BTreeMap::new();
    let mut driven = Vec::new();
    for r in &sim.records {
        if let Message::Odometry(o) = &r.msg
            && r.topic == topics::TRUTH
        {
            let p = o.pose.pose.position;
            truth.insert(o.header.stamp_ns, [p.x, p.y]);
            driven.push([p.x, p.y]);
        }
    }
    // it starts where every filter does: at the origin facing +x (Kingston's car faces
    // −2.208 rad in the reference's ENU frame)
    assert!((yaw0 + 2.208).abs() < 0.01, "start yaw {yaw0}");
    let first = sim
        .records
        .iter()
        .find_map(|r| match &r.msg {
            Message::Odometry(o) if r.topic == topics::TRUTH => Some(o.pose.pose.clone()),
            _ => None,
        })
        .unwrap();
    assert!(first.position.x.hypot(first.position.y) < 1e-9);
    assert!(first.orientation.k.abs() < 1e-9, "{:?}", first.orientation);
    let follow = reckon_twin::route::rms_distance_to_polyline(&driven, &line).unwrap();
    assert!(
        follow < 2.0,
        "the twin's truth is {follow:.2} m RMS off the reference path"
    );
    // and on the drive's timetable: every 300 s the twin is where the car was then (the
    // twin's clock starts at the recording's first record, the IMU CSV's first stamp; a twin
    // driven by its speed profile alone ran up to 1.3 km ahead of the car)
    let mut behind = Vec::new();
    for k in 2..=11 {
        let at = 300.0 * k as f64;
        let (_, p) = truth.range((at * 1e9) as i64..).next().unwrap();
        let i = reference
            .partition_point(|r| r.0 < t0 + at)
            .min(line.len() - 1);
        behind.push(((p[0] - line[i][0]).hypot(p[1] - line[i][1]), at));
    }
    let worst = behind
        .iter()
        .copied()
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(
        worst.0 < 100.0,
        "the twin is {:.0} m from the car at {} s",
        worst.0,
        worst.1
    );
    let (mut se, mut n) = (0.0, 0usize);
    for r in &sim.records {
        if let Message::Odometry(o) = &r.msg
            && r.topic == topics::GPS
            && let Some(t) = truth.get(&o.header.stamp_ns)
        {
            let p = o.pose.pose.position;
            se += (p.x - t[0]).powi(2) + (p.y - t[1]).powi(2);
            n += 1;
        }
    }
    let sim_rms = (se / n as f64).sqrt();
    assert!(
        (sim_rms / 4.8 - 1.0).abs() < 0.2,
        "the twin's GNSS RMS {sim_rms:.2} m vs the fixes' 4.8 m"
    );
    eprintln!(
        "kingston twin: {wall:.1} s, route {follow:.2} m RMS, at most {:.0} m from the car \
         (at {} s), bias {b:.3e} vs {rest_mean:.3e}, scale {s:.4} vs {ratio:.4}, GNSS {rms:.2} m \
         (twin {sim_rms:.2} m)",
        worst.0, worst.1
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn issue32_twin_check_on_kingston_compares_the_real_study_with_the_twin_seeds() {
    let Some(k) = data("kingston2008") else {
        return;
    };
    let d = tmp("kingston-check");
    let twin = d.join("k.toml");
    let (rec, truth) = (k.join("recording"), k.join("reference.tum"));
    let (rec, truth) = (rec.to_str().unwrap(), truth.to_str().unwrap());
    ok(&reckon(&[
        "twin",
        rec,
        "--gnss-topic",
        "/gps/fix",
        "--truth",
        truth,
        "-o",
        twin.to_str().unwrap(),
    ]));
    let common = [
        "--gnss-topic",
        "/gps/fix",
        "--truth",
        truth,
        "--outages",
        "every=300,length=120",
        "--filters",
        "ekf,eskf",
        "--drift-times",
        "30,60",
    ];
    let mut args = vec![
        "twin",
        "--check",
        rec,
        twin.to_str().unwrap(),
        "--seeds",
        "3",
        "--json",
    ];
    args.extend(common);
    let check: serde_json::Value = serde_json::from_str(&ok(&reckon(&args))).unwrap();
    let rows = check["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2 * 2, "2 filters × 2 drift times: {rows:?}");
    // the real column is `study --recording` of the same drive, outages and reference
    let mut study = vec![
        "study",
        "--recording",
        rec,
        "--sensors",
        "wheel+gyro+gnss",
        "--json",
    ];
    study.extend(common);
    let s: serde_json::Value = serde_json::from_str(&ok(&reckon(&study))).unwrap();
    for r in rows {
        let row = s["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["filter"] == r["filter"])
            .expect("the filter's study row");
        let key = format!("{}", r["drift_s"].as_f64().unwrap() as i64);
        let study_mean = row["drift_m"][&key]["mean"].as_f64().unwrap();
        assert!(
            (r["real_mean"].as_f64().unwrap() - study_mean).abs() < 1e-9,
            "{r} vs {row}"
        );
        // eleven windows; the first falls in the initial rest and is not scored
        assert_eq!(r["real_outages"], 10);
        assert_eq!(r["twin_seeds"], 3);
        let (p10, mean, p90) = (
            r["twin_p10"].as_f64().unwrap(),
            r["twin_mean"].as_f64().unwrap(),
            r["twin_p90"].as_f64().unwrap(),
        );
        assert!(p10 <= mean && mean <= p90, "{r}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

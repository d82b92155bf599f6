//! `simulate_until`: the first seconds of a run are the whole run's, record for record.

use reckon_sim::{Scenario, simulate, simulate_until};

/// quay-outage (GNSS with an outage, 60 Hz truth, 100 Hz IMU) with recording latencies on
/// the encoders, the IMU and the GNSS, so that records are held back across the cut.
fn scenario() -> Scenario {
    let mut sc = Scenario::builtin("quay-outage").expect("built-in");
    sc.duration_s = Some(60.0);
    sc.encoders.latency_s = 0.013;
    sc.imu.latency_s = 0.004;
    if let Some(g) = sc.gnss.as_mut() {
        g.latency_s = 0.25;
    }
    sc
}

#[test]
fn issue32_simulate_until_is_the_whole_runs_prefix() {
    let sc = scenario();
    let whole = simulate(&sc, 11);
    for until in [0.0, 7.3, 40.0, 45.06] {
        let part = simulate_until(&sc, 11, until);
        let cut = (until * 1e9).round() as i64;
        // every event up to the cut happened, none after it: the records made at or before
        // the cut are those of the whole run (log time = stamp + latency ≥ the stamp)
        let made = |r: &reckon_core::Record| r.stamp_ns() <= cut;
        let a: Vec<_> = part.records.iter().filter(|r| made(r)).collect();
        let b: Vec<_> = whole.records.iter().filter(|r| made(r)).collect();
        assert_eq!(a.len(), b.len(), "until {until} s");
        assert!(a == b, "until {until} s: the records differ");
        // and nothing made after the cut
        assert_eq!(a.len(), part.records.len(), "until {until} s");
        // the records logged by the cut come first, in the whole run's order
        let logged = |rs: &[reckon_core::Record]| -> Vec<reckon_core::Record> {
            rs.iter()
                .filter(|r| r.log_time_ns <= cut)
                .cloned()
                .collect()
        };
        assert!(
            logged(&part.records) == logged(&whole.records),
            "until {until} s"
        );
        assert!(
            part.summary.duration_s <= until + 1e-9,
            "until {until} s: ran to {} s",
            part.summary.duration_s
        );
    }
    // 100 Hz IMU, 60 Hz truth: 0 … 45.06 s holds 4507 IMU samples (k/100 ≤ 45.06) and
    // 2704 truth poses (k/60 ≤ 45.06, k ≤ 2703)
    let part = simulate_until(&sc, 11, 45.06);
    let count = |t: &str| part.records.iter().filter(|r| r.topic == t).count();
    assert_eq!(count("/imu"), 4507);
    assert_eq!(count("/simulation/p3d"), 2704);
    // past the end, the whole run
    assert!(simulate_until(&sc, 11, 1e6).records == whole.records);
}

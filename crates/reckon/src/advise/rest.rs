//! The initial rest cut (`advise`'s default; `--full-rest` turns it off): a long standstill
//! at the start of a waypoint route (a twin's 528 s on the Kingston drive) simulated as
//! [`SHORT_REST_S`].
//!
//! In a scenario with GNSS a run measures only the first outage (see
//! [`super::measure::dead_reckoning_window`]); what comes before it matters only through the
//! state the filters reach when it begins. On the Kingston twin the initial rest was 72 % of
//! each simulated drive, so [`shorten_initial_rest`] cuts it to [`SHORT_REST_S`] and moves
//! every GNSS outage, a timetable's waypoint times and the duration earlier by what was cut:
//! the route after the rest, the driving before the outage and the outage itself are the
//! scenario's.
//!
//! The drift after the rest does not depend on its length beyond the seeds' noise: on an
//! 80 m × 20 m quay loop (2.5 m/s, GNSS 5 Hz, the outage 20 s after moving off, 30 seeds) the
//! mean drift 30 s into the outage after 120 and 600 s of rest is 0.14 and 0.15 m for the ESKF
//! (wheel + IMU + GNSS), 0.58 and 0.50 m for robot_localization's EKF, 0.78 and 0.73 m for its
//! UKF, each difference within 1.3 standard errors (DESIGN.md).
//!
//! Only a waypoint route's stop at its first waypoint counts as the initial rest (the driver
//! waits there from the start), and only when the route does not come back to that waypoint
//! (a closed route driven more than once stops there again), and the first outage begins
//! after the rest. Anything else is simulated as written.

use reckon_sim::Scenario;
use reckon_sim::scenario::Route;

/// How long an initial rest a search simulates at most (unless `--full-rest`), s.
pub const SHORT_REST_S: f64 = 120.0;

/// What [`shorten_initial_rest`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ShortenedRest {
    /// The scenario with the rest cut and its outages and duration moved earlier.
    pub scenario: Scenario,
    /// The scenario's initial rest, s.
    pub rest_s: f64,
    /// The rest simulated, s (`keep_s`).
    pub kept_s: f64,
}

/// `scenario` with its initial rest cut to `keep_s` seconds and every GNSS outage, the
/// waypoint times of a timetable and the duration when one is given, moved earlier by what
/// was cut; `None` when there is no
/// initial rest longer than `keep_s` to cut, no GNSS or no GNSS outage (a search then
/// measures the whole drive, the rest included), or an outage that begins before the rest
/// ends: the scenario is then simulated as written.
pub fn shorten_initial_rest(scenario: &Scenario, keep_s: f64) -> Option<ShortenedRest> {
    let gnss = scenario.gnss.as_ref()?;
    let Ok(Route::Path { laps, closed, .. }) = scenario.route_resolved() else {
        return None;
    };
    if closed && laps > 1 {
        return None;
    }
    let rest_s: f64 = scenario
        .route
        .stops
        .iter()
        .filter(|s| s.waypoint == 0)
        .map(|s| s.duration_s)
        .sum();
    if !(keep_s >= 0.0 && rest_s > keep_s) {
        return None;
    }
    // without an outage the whole drive is measured, the rest included
    let first = gnss
        .outages
        .iter()
        .map(|o| o.start_s)
        .fold(f64::INFINITY, f64::min);
    if !(first.is_finite() && first >= rest_s) {
        return None;
    }
    let cut = rest_s - keep_s;
    let mut s = scenario.clone();
    s.route.stops.retain(|st| st.waypoint != 0);
    s.route.stops.insert(
        0,
        reckon_sim::scenario::Stop {
            waypoint: 0,
            duration_s: keep_s,
        },
    );
    if let Some(g) = s.gnss.as_mut() {
        for o in &mut g.outages {
            o.start_s -= cut;
            o.end_s -= cut;
        }
    }
    if let Some(d) = s.duration_s.as_mut() {
        *d -= cut;
    }
    // a timetable's waypoints after the rest are passed `cut` earlier
    if let Some(w) = s.route.waypoints.as_mut() {
        for p in w.iter_mut().skip(1) {
            if let Some(t) = p.time_s.as_mut() {
                *t = (*t - cut).max(0.0);
            }
        }
    }
    Some(ShortenedRest {
        scenario: s,
        rest_s,
        kept_s: keep_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quay_with_rest(rest_s: f64, outage: (f64, f64)) -> Scenario {
        let mut s = Scenario::builtin("quay-outage").expect("built-in");
        s.route.laps = Some(1);
        s.route.stops = vec![
            reckon_sim::scenario::Stop {
                waypoint: 0,
                duration_s: rest_s,
            },
            reckon_sim::scenario::Stop {
                waypoint: 2,
                duration_s: 5.0,
            },
        ];
        let g = s.gnss.as_mut().expect("GNSS");
        g.outages = vec![
            reckon_sim::scenario::Outage {
                start_s: outage.0,
                end_s: outage.1,
            },
            reckon_sim::scenario::Outage {
                start_s: outage.0 + 100.0,
                end_s: outage.1 + 100.0,
            },
        ];
        s.duration_s = Some(outage.1 + 200.0);
        s
    }

    #[test]
    fn issue32_the_initial_rest_is_cut_and_the_outages_move_by_what_was_cut() {
        let s = quay_with_rest(300.0, (340.0, 400.0));
        let r = shorten_initial_rest(&s, 120.0).expect("a rest to cut");
        assert_eq!((r.rest_s, r.kept_s), (300.0, 120.0));
        // 180 s cut: the outages 340–400 and 440–500 s become 160–220 and 260–320 s
        assert_eq!(
            r.scenario.gnss_outages(),
            vec![(160.0, 220.0), (260.0, 320.0)]
        );
        assert_eq!(r.scenario.duration_s, Some(600.0 - 180.0));
        let stops: Vec<(usize, f64)> = r
            .scenario
            .route
            .stops
            .iter()
            .map(|s| (s.waypoint, s.duration_s))
            .collect();
        assert_eq!(stops, vec![(0, 120.0), (2, 5.0)]);
        r.scenario.validate().expect("a valid scenario");
        // the route after the rest (waypoints, speed, the later stop) is the scenario's
        let mut route = r.scenario.route.clone();
        route.stops = s.route.stops.clone();
        assert_eq!(route, s.route);
        // and nothing else changes but the outages and the duration
        let mut back = r.scenario.clone();
        back.route = s.route.clone();
        back.gnss.as_mut().expect("GNSS").outages = s.gnss.as_ref().expect("GNSS").outages.clone();
        back.duration_s = s.duration_s;
        assert_eq!(back, s);
    }

    #[test]
    fn issue32_a_timetable_after_the_cut_rest_moves_earlier_by_the_cut() {
        let mut s = quay_with_rest(300.0, (340.0, 400.0));
        s.route.closed = Some(false);
        s.route.laps = Some(1);
        let w = s.route.waypoints.as_mut().expect("waypoints");
        for (i, p) in w.iter_mut().enumerate() {
            p.speed_mps = Some(2.5);
            // the first waypoint at 0 s, the rest after the 300 s rest, 10 s apart
            p.time_s = Some(if i == 0 { 0.0 } else { 300.0 + 10.0 * i as f64 });
        }
        s.validate().expect("a timetable");
        let r = shorten_initial_rest(&s, 120.0).expect("a rest to cut");
        let times: Vec<f64> = r
            .scenario
            .route
            .waypoints
            .as_ref()
            .expect("waypoints")
            .iter()
            .map(|p| p.time_s.expect("a time"))
            .collect();
        let want: Vec<f64> = (0..times.len())
            .map(|i| if i == 0 { 0.0 } else { 120.0 + 10.0 * i as f64 })
            .collect();
        assert_eq!(times, want);
        r.scenario.validate().expect("a valid scenario");
    }

    #[test]
    fn issue32_no_rest_to_cut_leaves_the_scenario_as_written() {
        // a rest no longer than what is kept
        assert_eq!(
            shorten_initial_rest(&quay_with_rest(120.0, (340.0, 400.0)), 120.0),
            None
        );
        // an outage that begins while the vehicle still stands
        assert_eq!(
            shorten_initial_rest(&quay_with_rest(300.0, (200.0, 260.0)), 120.0),
            None
        );
        // a closed route driven twice comes back to its first waypoint and stops again
        let mut twice = quay_with_rest(300.0, (340.0, 400.0));
        twice.route.laps = Some(2);
        twice.route.closed = Some(true);
        assert_eq!(shorten_initial_rest(&twice, 120.0), None);
        // an outage that begins the moment the rest ends is cut (boundary)
        assert!(shorten_initial_rest(&quay_with_rest(300.0, (300.0, 360.0)), 120.0).is_some());
        // no GNSS, or GNSS without an outage: the whole drive is measured
        let mut no_gnss = quay_with_rest(300.0, (340.0, 400.0));
        no_gnss.gnss = None;
        assert_eq!(shorten_initial_rest(&no_gnss, 120.0), None);
        let mut no_outage = quay_with_rest(300.0, (340.0, 400.0));
        no_outage.gnss.as_mut().expect("GNSS").outages.clear();
        assert_eq!(shorten_initial_rest(&no_outage, 120.0), None);
        // a rest at a later waypoint is not an initial rest
        let mut later = quay_with_rest(300.0, (340.0, 400.0));
        later.route.stops = vec![reckon_sim::scenario::Stop {
            waypoint: 1,
            duration_s: 300.0,
        }];
        assert_eq!(shorten_initial_rest(&later, 120.0), None);
        // a timed route (commands) has no waypoint stops
        let mut timed = Scenario::builtin("quay-outage").expect("built-in");
        timed.route = Scenario::builtin("thesis-route").expect("built-in").route;
        assert_eq!(shorten_initial_rest(&timed, 120.0), None);
        // the built-in scenarios have no long initial rest
        for (name, _) in reckon_sim::builtin::builtin_scenarios() {
            let s = Scenario::builtin(name).expect("built-in");
            assert_eq!(shorten_initial_rest(&s, SHORT_REST_S), None, "{name}");
        }
    }
}

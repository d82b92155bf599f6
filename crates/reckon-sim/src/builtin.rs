//! The built-in scenarios, written as scenario TOML (so they go through the same parser).

use crate::scenario::{Command, Scenario};

const THESIS_ROUTE: &str = r#"
name = "thesis-route"
description = "default: ~120 s mixed straights and turns at industrial speeds (thesis-like arbitrary drive)"
seed = 1
[vehicle]
# left/right rolling-radius mismatch of 0.3 % on the rear axle (docs/sensor-models.md §2.3: 0.1–0.5 %)
wheel_radius_error = [0.002, -0.001, 0.0015, -0.0015]
[route]
commands = [
  { t = 0.0,   speed_mps = 0.0, steer_rad = 0.0 },
  { t = 3.0,   speed_mps = 1.5, steer_rad = 0.0 },
  { t = 13.0,  speed_mps = 1.5, steer_rad = 0.35 },
  { t = 19.0,  speed_mps = 2.5, steer_rad = 0.0 },
  { t = 31.0,  speed_mps = 2.5, steer_rad = -0.2 },
  { t = 39.0,  speed_mps = 2.5, steer_rad = 0.0 },
  { t = 49.0,  speed_mps = 1.2, steer_rad = 0.5 },
  { t = 56.0,  speed_mps = 2.0, steer_rad = 0.0 },
  { t = 68.0,  speed_mps = 2.0, steer_rad = -0.3 },
  { t = 73.0,  speed_mps = 2.0, steer_rad = 0.15 },
  { t = 79.0,  speed_mps = 3.0, steer_rad = 0.0 },
  { t = 92.0,  speed_mps = 1.5, steer_rad = 0.25 },
  { t = 100.0, speed_mps = 1.5, steer_rad = 0.0 },
  { t = 110.0, speed_mps = 0.0, steer_rad = 0.0 },
]
end_s = 120.0
"#;

const STRAIGHT: &str = r#"
name = "straight"
description = "3 s at rest, 60 s straight at 1.5 m/s, stop"
[route]
commands = [
  { t = 0.0,  speed_mps = 0.0, steer_rad = 0.0 },
  { t = 3.0,  speed_mps = 1.5, steer_rad = 0.0 },
  { t = 63.0, speed_mps = 0.0, steer_rad = 0.0 },
]
end_s = 70.0
"#;

const CIRCLE: &str = r#"
name = "circle"
description = "two laps of a 9 m radius circle (steer 0.3 rad) at 1.5 m/s"
[route]
commands = [
  { t = 0.0,  speed_mps = 0.0, steer_rad = 0.3 },
  { t = 2.0,  speed_mps = 1.5, steer_rad = 0.3 },
  { t = 78.0, speed_mps = 0.0, steer_rad = 0.3 },
]
end_s = 82.0
"#;

const FIGURE_EIGHT: &str = r#"
name = "figure-eight"
description = "two laps of a 40 m × 16 m figure eight (lemniscate waypoints, pure pursuit) at 1.5 m/s"
[route]
waypoints = [
  [0.0, 0.0], [3.43, 3.03], [6.82, 5.70], [10.12, 7.67], [13.25, 8.66], [16.12, 8.48],
  [18.55, 7.05], [20.0, 4.74], [20.55, 1.87], [20.0, -1.0], [18.6, -3.9], [16.12, -6.2],
  [13.25, -7.4], [10.12, -7.4], [6.82, -6.0], [3.43, -3.3], [0.0, 0.0],
  [-3.43, 3.03], [-6.82, 5.70], [-10.12, 7.67], [-13.25, 8.66], [-16.12, 8.48],
  [-18.55, 7.05], [-20.0, 4.74], [-20.55, 1.87], [-20.0, -1.0], [-18.6, -3.9], [-16.12, -6.2],
  [-13.25, -7.4], [-10.12, -7.4], [-6.82, -6.0], [-3.43, -3.3], [0.0, 0.0],
]
speed_mps = 1.5
laps = 2
lookahead_m = 3.0
"#;

const SQUARE_CW: &str = r#"
name = "square-cw"
description = "UMBmark-style: 5 clockwise laps of a 10 m square at 1.0 m/s"
[route]
waypoints = [[0.0, 0.0], [10.0, 0.0], [10.0, -10.0], [0.0, -10.0]]
speed_mps = 1.0
laps = 5
closed = true
lookahead_m = 2.5
"#;

const SQUARE_CCW: &str = r#"
name = "square-ccw"
description = "UMBmark-style: 5 counter-clockwise laps of a 10 m square at 1.0 m/s"
[route]
waypoints = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
speed_mps = 1.0
laps = 5
closed = true
lookahead_m = 2.5
"#;

const STANDSTILL: &str = r#"
name = "standstill"
description = "120 s at rest (IMU bias and noise only)"
[route]
commands = [{ t = 0.0, speed_mps = 0.0, steer_rad = 0.0 }]
end_s = 120.0
"#;

const QUAY_OUTAGE: &str = r#"
name = "quay-outage"
description = "two laps of an 80 m × 20 m quay loop at 2.5 m/s, 2 t payload, tyres 1 % under nominal radius; GNSS, outage from 40 s to 100 s"
[vehicle]
payload_kg = 2000.0
wheel_radius_error = [-0.01, -0.01, -0.01, -0.01]
[route]
waypoints = [[0.0, 0.0], [80.0, 0.0], [80.0, 20.0], [0.0, 20.0]]
speed_mps = 2.5
laps = 2
closed = true
lookahead_m = 4.0
[gnss]
rate_hz = 5.0
noise_m = 0.02
outages = [{ start_s = 40.0, end_s = 100.0 }]
"#;

const WAREHOUSE_LOOPS: &str = r#"
name = "warehouse-loops"
description = "three laps through two 30 m aisles of a warehouse at 1.5 m/s (many 90° turns)"
[route]
waypoints = [
  [0.0, 0.0], [30.0, 0.0], [30.0, 6.0], [0.0, 6.0], [0.0, 12.0], [30.0, 12.0],
  [30.0, 18.0], [-6.0, 18.0], [-6.0, 0.0],
]
speed_mps = 1.5
laps = 3
closed = true
lookahead_m = 2.5
"#;

const SLIPPERY_PATCH: &str = r#"
name = "slippery-patch"
description = "accelerating hard, turning and braking across a wet steel plate (μ = 0.2) at up to 4 m/s: the drive wheels spin and lock"
[vehicle]
max_accel_mps2 = 1.2
[route]
commands = [
  { t = 0.0,  speed_mps = 0.0, steer_rad = 0.0 },
  { t = 2.0,  speed_mps = 2.0, steer_rad = 0.0 },
  { t = 8.0,  speed_mps = 4.0, steer_rad = 0.0 },
  { t = 13.0, speed_mps = 4.0, steer_rad = 0.25 },
  { t = 17.0, speed_mps = 0.0, steer_rad = 0.0 },
  { t = 24.0, speed_mps = 1.5, steer_rad = 0.0 },
  { t = 34.0, speed_mps = 0.0, steer_rad = 0.0 },
]
end_s = 40.0
[floor]
friction_patches = [{ x_min = 10.0, x_max = 60.0, y_min = -30.0, y_max = 30.0, friction = 0.2 }]
"#;

const ALL: &[(&str, &str)] = &[
    ("thesis-route", THESIS_ROUTE),
    ("straight", STRAIGHT),
    ("circle", CIRCLE),
    ("figure-eight", FIGURE_EIGHT),
    ("square-cw", SQUARE_CW),
    ("square-ccw", SQUARE_CCW),
    ("standstill", STANDSTILL),
    ("quay-outage", QUAY_OUTAGE),
    ("warehouse-loops", WAREHOUSE_LOOPS),
    ("slippery-patch", SLIPPERY_PATCH),
];

/// The TOML text of a built-in scenario.
pub fn builtin_toml(name: &str) -> Option<&'static str> {
    ALL.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

pub(crate) fn builtin(name: &str) -> Option<Scenario> {
    builtin_toml(name).and_then(|t| Scenario::from_toml_str(t).ok())
}

/// Name and one-line description of every built-in scenario (the first is the default).
pub fn builtin_scenarios() -> Vec<(&'static str, &'static str)> {
    ALL.iter()
        .map(|(n, t)| {
            let d = t
                .lines()
                .find_map(|l| l.strip_prefix("description = \""))
                .and_then(|l| l.strip_suffix('"'))
                .unwrap_or("");
            (*n, d)
        })
        .collect()
}

/// The route of `thesis-route` (also the default route of a scenario without one).
pub(crate) fn thesis_route() -> crate::scenario::Route {
    #[derive(serde::Deserialize)]
    struct R {
        route: Inner,
    }
    #[derive(serde::Deserialize)]
    struct Inner {
        commands: Vec<Command>,
        end_s: f64,
    }
    let (commands, end_s) = toml::from_str::<R>(THESIS_ROUTE)
        .map(|t| (t.route.commands, t.route.end_s))
        .unwrap_or_default();
    crate::scenario::Route::Commands { commands, end_s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_and_validates() {
        for (name, _) in builtin_scenarios() {
            let s = Scenario::builtin(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(s.name, name);
            assert!(s.duration_s() > 10.0);
        }
        assert_eq!(builtin_scenarios()[0].0, "thesis-route");
        let crate::scenario::Route::Commands { commands, end_s } = thesis_route() else {
            panic!("thesis-route has timed commands")
        };
        assert_eq!((commands.len(), end_s), (14, 120.0));
    }

    #[test]
    fn quay_outage_exposes_its_outage() {
        let s = Scenario::builtin("quay-outage").unwrap();
        assert_eq!(s.gnss_outages(), vec![(40.0, 100.0)]);
        assert!(
            Scenario::builtin("thesis-route")
                .unwrap()
                .gnss_outages()
                .is_empty()
        );
    }
}

//! Running a filter over a simulated recording, uniformly for every filter kind, and turning
//! its estimates into an evaluation trajectory.
//!
//! The sensor-set presets (which topics and state entries each set fuses) live with the
//! filters in `reckon_filter::preset`; this module only wires recordings to them.

use anyhow::{Result, anyhow, bail};
use nalgebra::{Isometry3, SMatrix, SVector, Translation3};
use reckon_core::Record;
use reckon_core::rotation::quat_from_rpy;
use reckon_eval::{PositionYawCovariance, Trajectory};
use reckon_filter::eskf::{EskfConfig, ImuProfile};
use reckon_filter::estimator::Covariance;
use reckon_filter::state::{PITCH, ROLL, VX, X, Y, YAW, Z};
use reckon_filter::{Estimate, Estimator, FilterConfig, FilterKind, FilterSpec};

use crate::setup::FileConfig;

pub use reckon_filter::{Core, FilterName};

/// The thesis' four sensor sets (table 4.1 rows), as the names studies label rows with.
pub fn thesis_sensor_sets() -> Vec<String> {
    reckon_filter::SensorSet::THESIS
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// Whether the sensor set `sensors` (any spelling [`reckon_filter::SensorSet`] parses) fuses
/// GNSS; a name that does not parse fuses nothing.
pub fn fuses_gnss(sensors: &str) -> bool {
    sensors
        .parse::<reckon_filter::SensorSet>()
        .is_ok_and(|s| s.gnss)
}

/// Checks a sensor-set name against the presets.
pub fn check_sensor_set(name: &str) -> Result<()> {
    reckon_filter::preset(name)
        .map(|_| ())
        .map_err(|e| anyhow!("sensor set '{name}': {e}"))
}

/// JSON key for a drift time: "5" for 5.0 s, "2.5" for 2.5 s.
pub fn time_key(t: f64) -> String {
    if t.fract() == 0.0 {
        format!("{t:.0}")
    } else {
        format!("{t}")
    }
}

/// A filter's output as an evaluation trajectory (pose covariance included) plus the forward
/// body speed of each estimate.
pub struct FusedTrajectory {
    /// The estimated poses in the filter's world frame, with their 6×6 pose covariances.
    pub trajectory: Trajectory,
    /// The forward speed (base_link x) of each estimate, m/s, one per trajectory pose.
    pub forward_speed: Vec<f64>,
}

/// Builds a trajectory from rl-layout estimates as they are published (pose covariance = the
/// 6×6 pose block), so a run never holds all its full estimates at once.
struct TrajectoryBuilder {
    stamps: Vec<f64>,
    poses: Vec<Isometry3<f64>>,
    covs: Vec<PositionYawCovariance>,
    speed: Vec<f64>,
}

impl TrajectoryBuilder {
    /// Room for `n` estimates (callers pass the record count: the ESKF publishes at most one
    /// estimate per record).
    fn with_capacity(n: usize) -> Self {
        TrajectoryBuilder {
            stamps: Vec::with_capacity(n),
            poses: Vec::with_capacity(n),
            covs: Vec::with_capacity(n),
            speed: Vec::with_capacity(n),
        }
    }

    fn push(&mut self, e: &Estimate) {
        self.push_parts(e.stamp_ns, &e.state, &e.covariance);
    }

    fn push_parts(&mut self, stamp_ns: i64, s: &SVector<f64, 15>, cov: &SMatrix<f64, 15, 15>) {
        self.stamps.push(reckon_core::time::ns_to_s(stamp_ns));
        self.poses.push(Isometry3::from_parts(
            Translation3::new(s[X], s[Y], s[Z]),
            quat_from_rpy(s[ROLL], s[PITCH], s[YAW]),
        ));
        self.covs
            .push(PositionYawCovariance::from_fn6(|i, j| cov[(i, j)]));
        self.speed.push(s[VX]);
    }

    fn finish(self) -> Result<FusedTrajectory> {
        if self.stamps.is_empty() {
            bail!("the filter produced no estimate (no usable measurement on its topics)");
        }
        let mut trajectory = Trajectory::new(self.stamps, self.poses)?;
        trajectory.pose_covariance = Some(self.covs);
        Ok(FusedTrajectory {
            trajectory,
            forward_speed: self.speed,
        })
    }
}

/// Converts rl-layout estimates into a trajectory (pose covariance = the 6×6 pose block).
pub fn trajectory_of(estimates: &[Estimate]) -> Result<FusedTrajectory> {
    let mut b = TrajectoryBuilder::with_capacity(estimates.len());
    for e in estimates {
        b.push(e);
    }
    b.finish()
}

/// The ESKF's IMU noise preset for a simulator profile name (the two share their names); a
/// name the ESKF has no preset for is an error naming it and the choices.
pub fn eskf_profile(sim_profile: &str) -> Result<ImuProfile> {
    ImuProfile::NAMED
        .iter()
        .find(|(_, n)| *n == sim_profile)
        .map(|(p, _)| *p)
        .ok_or_else(|| {
            anyhow!(
                "IMU profile '{sim_profile}': the ESKF has no noise preset of that name (known: {})",
                ImuProfile::NAMED.map(|(_, n)| n).join(", ")
            )
        })
}

/// Runs `filter` with the preset for `sensors` over a reckon-simulated recording
/// ([`fuse_simulated_with`] without a configuration file).
pub fn fuse_simulated(
    filter: FilterName,
    sensors: &str,
    imu_profile: &str,
    records: &[Record],
) -> Result<FusedTrajectory> {
    fuse_simulated_with(filter, sensors, imu_profile, records, None)
}

/// The filter a study runs on a simulated recording whose IMU follows the simulator profile
/// `imu_profile`: the preset for `sensors`, or `file` where it applies to the filter (rl
/// parameters: EKF and UKF; an ESKF configuration: the ESKF). The ESKF preset takes its noise
/// model from the profile, as a user would from the datasheet; the rl presets use their
/// default Q and the covariances in the messages.
pub fn simulated_spec(
    filter: FilterName,
    sensors: &str,
    imu_profile: &str,
    file: Option<&FileConfig>,
) -> Result<FilterSpec> {
    let spec = FilterSpec::preset(filter, sensors, eskf_profile(imu_profile)?)
        .map_err(|e| anyhow!("sensor set '{sensors}': {e}"))?;
    Ok(match file {
        Some(f) => spec.with_file(f),
        None => spec,
    })
}

/// Runs `filter` over a reckon-simulated recording ([`simulated_spec`]).
pub fn fuse_simulated_with(
    filter: FilterName,
    sensors: &str,
    imu_profile: &str,
    records: &[Record],
    file: Option<&FileConfig>,
) -> Result<FusedTrajectory> {
    fuse_spec(
        &simulated_spec(filter, sensors, imu_profile, file)?,
        records,
    )
}

/// Builds the filter of `spec` and runs it over `records` in memory
/// ([`run_in_memory`]); the trajectory keeps the pose covariance only.
pub fn fuse_spec(spec: &FilterSpec, records: &[Record]) -> Result<FusedTrajectory> {
    fuse_spec_of(spec, records)
}

/// [`fuse_simulated`] over a recording held as references (records shared with other
/// recordings, not copied); the same estimates as over the records themselves.
pub fn fuse_simulated_refs(
    filter: FilterName,
    sensors: &str,
    imu_profile: &str,
    records: &[&Record],
) -> Result<FusedTrajectory> {
    fuse_spec_of(
        &simulated_spec(filter, sensors, imu_profile, None)?,
        records,
    )
}

fn fuse_spec_of<R: std::borrow::Borrow<Record>>(
    spec: &FilterSpec,
    records: &[R],
) -> Result<FusedTrajectory> {
    let mut est = spec.build().map_err(|e| anyhow!("{e}"))?;
    est.publish_covariance(Covariance::Pose);
    let mut b = TrajectoryBuilder::with_capacity(records.len());
    run_records(est.as_mut(), records, &mut |e| b.push(&e))?;
    b.finish()
}

/// Runs an estimator over records held in memory, each estimate to `sink`: in the order given,
/// or in stamp order for an estimator that reads its inputs by stamp
/// ([`Estimator::reads_in_stamp_order`]). An estimate that is not finite is an error.
pub fn run_in_memory(
    est: &mut dyn Estimator,
    records: &[Record],
    sink: &mut dyn FnMut(Estimate),
) -> Result<()> {
    run_records(est, records, sink)
}

fn run_records<R: std::borrow::Borrow<Record>>(
    est: &mut dyn Estimator,
    records: &[R],
    sink: &mut dyn FnMut(Estimate),
) -> Result<()> {
    let mut bad: Option<(i64, String)> = None;
    let mut step = |est: &mut dyn Estimator, r: &Record| {
        est.process(r, &mut |e| {
            if bad.is_none() && !e.is_finite() {
                bad = Some((e.stamp_ns, r.topic.clone()));
            }
            sink(e)
        });
    };
    if !est.reads_in_stamp_order() || records.is_sorted_by_key(|r| r.borrow().stamp_ns()) {
        for r in records {
            step(est, r.borrow());
        }
    } else {
        let mut order: Vec<usize> = (0..records.len()).collect();
        order.sort_by_key(|&i| records[i].borrow().stamp_ns());
        for &i in &order {
            step(est, records[i].borrow());
        }
    }
    est.finish(&mut |e| sink(e));
    if let Some((t, topic)) = bad {
        bail!(
            "the {} estimate at t = {} s is not finite (after a message on {topic}): a \
             configuration value or an input sample is out of range",
            est.name(),
            reckon_core::time::Seconds(t)
        );
    }
    Ok(())
}

/// Runs the ESKF with `cfg` over `records` (in stamp order, as `reckon_filter::eskf::run`).
pub fn fuse_eskf(cfg: &EskfConfig, records: &[Record]) -> Result<FusedTrajectory> {
    let spec = FilterSpec::Eskf {
        config: Box::new(cfg.clone()),
        transforms: Vec::new(),
    };
    fuse_spec(&spec, records)
}

/// Runs an rl filter (EKF or UKF) with `config` over `records` (no extra transforms: the
/// recording's `/tf_static` places its sensors).
pub fn fuse_rl(
    kind: FilterKind,
    config: FilterConfig,
    records: &[Record],
) -> Result<FusedTrajectory> {
    let spec = FilterSpec::Rl {
        kind,
        config: Box::new(config),
        transforms: Vec::new(),
    };
    fuse_spec(&spec, records)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::estimator::{Publish, Subscription, TopicFilter};
    use reckon_filter::node::InputCounts;
    use reckon_filter::state::{StateCovariance, StateVector};
    use std::collections::BTreeMap;

    /// An estimator whose x becomes NaN at its third input (what a bad configuration value
    /// would do), publishing one estimate per input.
    struct GoesNan {
        n: i64,
    }

    impl Estimator for GoesNan {
        fn name(&self) -> &'static str {
            "test"
        }
        fn wants(&self) -> TopicFilter {
            Box::new(|_| true)
        }
        fn input_topics(&self) -> Vec<String> {
            vec!["/imu".into()]
        }
        fn subscriptions(&self) -> Vec<Subscription> {
            Vec::new()
        }
        fn process(&mut self, rec: &Record, out: Publish<'_>) {
            self.n += 1;
            let mut state = StateVector::zeros();
            if self.n >= 3 {
                state[0] = f64::NAN;
            }
            out(Estimate {
                stamp_ns: rec.log_time_ns,
                state,
                covariance: StateCovariance::identity(),
            });
        }
        fn advance(&mut self, _now_ns: i64, _out: Publish<'_>) {}
        fn finish(&mut self, _out: Publish<'_>) {}
        fn latest(&self) -> Option<Estimate> {
            None
        }
        fn publish_hz(&self) -> Option<f64> {
            None
        }
        fn output_frames(&self) -> (String, String) {
            ("odom".into(), "base_link".into())
        }
        fn inputs(&self) -> BTreeMap<String, InputCounts> {
            BTreeMap::new()
        }
        fn warnings(&self) -> Vec<String> {
            Vec::new()
        }
        fn summary(&self) -> serde_json::Map<String, serde_json::Value> {
            serde_json::Map::new()
        }
        fn report(&self) -> Vec<String> {
            Vec::new()
        }
    }

    #[test]
    fn issue34_a_non_finite_estimate_is_an_error_naming_the_time_and_the_input() {
        let records: Vec<Record> = (1..=5)
            .map(|k| Record {
                topic: "/imu".into(),
                log_time_ns: k * 1_000_000_000,
                msg: reckon_core::msg::Message::Imu(Default::default()),
            })
            .collect();
        let mut seen = 0;
        let e = run_in_memory(&mut GoesNan { n: 0 }, &records, &mut |_| seen += 1)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the test estimate at t = 3") && e.contains("after a message on /imu"),
            "{e}"
        );
        assert!(e.contains("not finite"), "{e}");
    }
}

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
use reckon_filter::state::{PITCH, ROLL, VX, X, Y, YAW, Z};
use reckon_filter::{Estimate, FilterConfig, FilterKind, Node};

use crate::setup::FileConfig;

/// The filters a study can run (`--filter`, `--filters`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, clap::ValueEnum)]
pub enum FilterName {
    Ekf,
    Ukf,
    Eskf,
}

impl FilterName {
    /// Every filter that exists, in table order.
    pub const ALL: [FilterName; 3] = [FilterName::Ekf, FilterName::Ukf, FilterName::Eskf];

    pub fn parse(s: &str) -> Result<FilterName> {
        match s.trim() {
            "ekf" => Ok(FilterName::Ekf),
            "ukf" => Ok(FilterName::Ukf),
            "eskf" => Ok(FilterName::Eskf),
            other => bail!(
                "unknown filter '{other}' (known: {})",
                Self::ALL.map(|f| f.to_string()).join(", ")
            ),
        }
    }
}

impl std::fmt::Display for FilterName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FilterName::Ekf => "ekf",
            FilterName::Ukf => "ukf",
            FilterName::Eskf => "eskf",
        })
    }
}

/// The thesis' four sensor sets (table 4.1 rows).
pub const THESIS_SENSOR_SETS: [&str; 4] = ["wheel", "wheel+gyro", "wheel+imu", "imu"];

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
    pub trajectory: Trajectory,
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

/// The ESKF's IMU noise preset for a simulator profile name (unknown names: industrial).
pub fn eskf_profile(sim_profile: &str) -> ImuProfile {
    match sim_profile {
        "ideal" => ImuProfile::Ideal,
        "cheap" => ImuProfile::Cheap,
        "tactical" => ImuProfile::Tactical,
        _ => ImuProfile::Industrial,
    }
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

/// Runs `filter` over a reckon-simulated recording whose IMU follows the simulator profile
/// `imu_profile`: with the preset for `sensors`, or with `file` where it applies to the filter
/// (rl parameters: EKF and UKF; an ESKF configuration: the ESKF). The ESKF preset takes its
/// noise model from the profile, as a user would from the datasheet; the rl presets use their
/// default Q and the covariances in the messages.
pub fn fuse_simulated_with(
    filter: FilterName,
    sensors: &str,
    imu_profile: &str,
    records: &[Record],
    file: Option<&FileConfig>,
) -> Result<FusedTrajectory> {
    let kind = match filter {
        FilterName::Ekf => FilterKind::Ekf,
        FilterName::Ukf => FilterKind::Ukf,
        FilterName::Eskf => {
            if let Some(FileConfig::Eskf(cfg)) = file {
                return fuse_eskf(cfg, records);
            }
            let cfg = EskfConfig::for_sensor_set(sensors, eskf_profile(imu_profile))
                .map_err(|e| anyhow!("sensor set '{sensors}': {e}"))?;
            return fuse_eskf(&cfg, records);
        }
    };
    let config = match file {
        Some(FileConfig::Rl(c)) => (**c).clone(),
        _ => reckon_filter::preset(sensors).map_err(|e| anyhow!("sensor set '{sensors}': {e}"))?,
    };
    fuse_rl(kind, config, records)
}

/// Runs the ESKF with `cfg` over `records` (in stamp order, as `reckon_filter::eskf::run`).
pub fn fuse_eskf(cfg: &EskfConfig, records: &[Record]) -> Result<FusedTrajectory> {
    let mut b = TrajectoryBuilder::with_capacity(records.len());
    // the trajectory keeps the pose block's (x, y, z, yaw) entries alone
    reckon_filter::eskf::run_publishing(
        cfg,
        records,
        reckon_filter::eskf::Published::Pose,
        &mut |e| b.push_parts(e.stamp_ns, &e.state, &e.covariance),
    )
    .map_err(|e| anyhow!("{e}"))?;
    b.finish()
}

/// Runs an rl filter (EKF or UKF) with `config` over `records` (no extra transforms: the
/// recording's `/tf_static` places its sensors).
pub fn fuse_rl(
    kind: FilterKind,
    config: FilterConfig,
    records: &[Record],
) -> Result<FusedTrajectory> {
    let mut node = Node::new(config, kind, &[]).map_err(|e| anyhow!("{e}"))?;
    let mut b = TrajectoryBuilder::with_capacity(records.len());
    for r in records {
        node.process_with(r, &mut |e| b.push(&e));
    }
    for e in node.finish() {
        b.push(&e);
    }
    b.finish()
}

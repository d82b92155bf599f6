//! One interface for every estimator reckon runs: the robot_localization node (EKF, UKF), the
//! error-state filter and plain integration. A replay, a study, `tune` and the live node drive
//! any of them through [`Estimator`] alone, and [`FilterSpec`] builds any of them from a
//! resolved description, so the filter kind is matched once, here.
//!
//! The contract, for records in log-time order:
//! - [`Estimator::wants`] names the topics the estimator reads; a replay may pass the others
//!   over undecoded, telling the estimator only their times through [`Estimator::advance`].
//! - [`Estimator::process`] reads one record; [`Estimator::advance`] moves the clock to a time
//!   without a record; [`Estimator::finish`] ends the input. Each hands the estimates it
//!   publishes to `out` as they are made, in the common rl state layout ([`Estimate`], read
//!   through its named accessors).
//! - [`Estimator::summary`] gives the estimator's own keys of `fuse --json`, and
//!   [`Estimator::report`] its lines of the text summary.

use crate::Estimate;
use crate::config::FilterConfig;
use crate::eskf::{EskfConfig, EskfNode};
use crate::frames::GivenTransforms;
use crate::plain::{PlainConfig, PlainIntegrator};
use crate::{FilterKind, InputCounts, Node};
use reckon_core::msg::{Record, TransformStamped};
use std::collections::BTreeMap;

/// A live input: the topic, its ROS 2 message type, the subscription's queue depth.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Subscription {
    pub topic: String,
    pub ros2_type: &'static str,
    pub queue: usize,
}

/// An estimator's own status for the live node (published once a second on `NAME/status`).
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// The status topic's prefix and the diagnostic's name (`eskf`).
    pub name: &'static str,
    /// Whether something needs attention (the message says what).
    pub warn: bool,
    pub message: String,
    pub values: Vec<(String, String)>,
}

/// Where published estimates go.
pub type Publish<'a> = &'a mut dyn FnMut(Estimate);

/// Which topics an estimator reads.
pub type TopicFilter = Box<dyn Fn(&str) -> bool + Send + Sync + 'static>;

/// A state estimator over time-ordered records (see the module docs).
pub trait Estimator: Send {
    /// Its name as the command line writes it (`ekf`, `ukf`, `eskf`, `plain`).
    fn name(&self) -> &'static str;
    /// The topics it reads.
    fn wants(&self) -> TopicFilter;
    /// The input topics its configuration names (a recording lacking all of them is refused).
    fn input_topics(&self) -> Vec<String>;
    /// What it subscribes to on a live graph.
    fn subscriptions(&self) -> Vec<Subscription>;
    /// Its own live status, when it has one.
    fn status(&self) -> Option<Status> {
        None
    }
    /// Reads one record.
    fn process(&mut self, rec: &Record, out: Publish<'_>);
    /// Moves the clock to `now_ns` (a record not read, or a live timer).
    fn advance(&mut self, now_ns: i64, out: Publish<'_>);
    /// Ends the input.
    fn finish(&mut self, out: Publish<'_>);
    /// The latest published estimate.
    fn latest(&self) -> Option<Estimate>;
    /// How often it publishes on its own clock, Hz (`None`: only when an input arrives). A
    /// replay bounds the cycles a gap in the recording may cost by it.
    fn publish_hz(&self) -> Option<f64>;
    /// The frames of its output: (world, child).
    fn output_frames(&self) -> (String, String);
    /// Per input topic: messages used, rejected (gated), skipped (unusable), and why.
    fn inputs(&self) -> BTreeMap<String, InputCounts>;
    /// Its warnings so far.
    fn warnings(&self) -> Vec<String>;
    /// The estimator's own keys of the `fuse --json` object (`inputs` included).
    fn summary(&self) -> serde_json::Map<String, serde_json::Value>;
    /// Its lines of the text summary, after the final pose.
    fn report(&self) -> Vec<String>;
    /// Which covariance the consumer reads: the rest need not be computed (it may be NaN).
    fn publish_covariance(&mut self, _needed: Covariance) {}
    /// The consumer reads poses only ([`Covariance::None`]).
    fn skip_covariance(&mut self) {
        self.publish_covariance(Covariance::None);
    }
    /// Whether records held in memory should reach it in stamp order (rather than log order).
    fn reads_in_stamp_order(&self) -> bool {
        false
    }
    /// Publish on a timer of `frequency_hz` (the live node) instead of at every estimate, for
    /// an estimator that publishes per input.
    fn publish_on_timer(&mut self, _frequency_hz: f64) {}
}

/// A timer publishing an estimator's latest estimate once per period (the live node's
/// [`Estimator::publish_on_timer`]): the first call starts it, ticks missed while idle are
/// skipped, and the same estimate is never published twice.
#[derive(Debug, Clone, PartialEq)]
pub struct PublishTimer {
    period_ns: i64,
    next_tick_ns: Option<i64>,
    published_ns: Option<i64>,
}

impl PublishTimer {
    /// A timer of `frequency_hz` (a positive rate; the period is at least 1 ns).
    pub fn new(frequency_hz: f64) -> Self {
        PublishTimer {
            period_ns: (1e9 / frequency_hz).round().max(1.0) as i64,
            next_tick_ns: None,
            published_ns: None,
        }
    }

    /// At `now_ns`: `latest`, when a tick is due and it was not published yet.
    pub fn tick(&mut self, now_ns: i64, latest: Option<&Estimate>) -> Option<Estimate> {
        let due = match self.next_tick_ns {
            None => {
                self.next_tick_ns = Some(now_ns + self.period_ns);
                false
            }
            Some(t) if now_ns >= t => {
                // one publication per tick, skipping ticks missed while idle
                let behind = (now_ns - t) / self.period_ns + 1;
                self.next_tick_ns = Some(t + behind * self.period_ns);
                true
            }
            Some(_) => false,
        };
        match latest {
            Some(e) if due && self.published_ns != Some(e.stamp_ns) => {
                self.published_ns = Some(e.stamp_ns);
                Some(e.clone())
            }
            _ => None,
        }
    }
}

/// Which part of the covariance a consumer of estimates reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Covariance {
    /// All of it.
    Full,
    /// The 6×6 pose block (NEES, the tune NLL); the other entries may be NaN.
    Pose,
    /// None (poses only); every entry may be NaN.
    None,
}

/// A configuration file's contents: robot_localization parameters (for the EKF and the UKF)
/// or an ESKF configuration.
#[derive(Debug, Clone)]
pub enum ConfigFile {
    Rl(Box<FilterConfig>),
    Eskf(Box<EskfConfig>),
}

/// A filter resolved from flags and files: what to build, fully configured.
#[derive(Debug, Clone)]
pub enum FilterSpec {
    /// robot_localization's EKF or UKF with its parameters and static transforms.
    Rl {
        kind: FilterKind,
        config: Box<FilterConfig>,
        transforms: Vec<TransformStamped>,
    },
    /// The error-state filter (its transforms are added along its frame graph).
    Eskf {
        config: Box<EskfConfig>,
        transforms: Vec<TransformStamped>,
    },
    /// Plain integration: speed × heading from the gyro.
    Plain {
        config: Box<PlainConfig>,
        transforms: Vec<TransformStamped>,
    },
}

/// A filter that could not be built.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

impl FilterSpec {
    /// The filter's name (`ekf`, `ukf`, `eskf`, `plain`).
    pub fn name(&self) -> &'static str {
        match self {
            FilterSpec::Rl { kind, .. } => kind.name(),
            FilterSpec::Eskf { .. } => "eskf",
            FilterSpec::Plain { .. } => "plain",
        }
    }

    /// The preset of filter `name` for the sensor set
    /// `sensors` of a reckon-simulated recording; the ESKF's IMU noise from `imu`.
    pub fn preset(
        name: crate::FilterName,
        sensors: &str,
        imu: crate::eskf::ImuProfile,
    ) -> Result<FilterSpec, SpecError> {
        let err = |e: &dyn std::fmt::Display| SpecError(e.to_string());
        let rl = |kind| -> Result<FilterSpec, SpecError> {
            Ok(FilterSpec::Rl {
                kind,
                config: Box::new(crate::preset(sensors).map_err(|e| err(&e))?),
                transforms: Vec::new(),
            })
        };
        match name {
            crate::FilterName::Ekf => rl(FilterKind::Ekf),
            crate::FilterName::Ukf => rl(FilterKind::Ukf),
            crate::FilterName::Eskf => Ok(FilterSpec::Eskf {
                config: Box::new(EskfConfig::for_sensor_set(sensors, imu).map_err(|e| err(&e))?),
                transforms: Vec::new(),
            }),
            crate::FilterName::Plain => {
                let set: crate::SensorSet = sensors.parse().map_err(|e| err(&e))?;
                Ok(FilterSpec::Plain {
                    config: Box::new(PlainConfig::for_set(set).map_err(|e| err(&e))?),
                    transforms: Vec::new(),
                })
            }
        }
    }

    /// This spec with the file's configuration where it applies to the filter (rl parameters:
    /// EKF and UKF; an ESKF configuration: the ESKF), its transforms kept.
    pub fn with_file(self, file: &ConfigFile) -> FilterSpec {
        match (self, file) {
            (
                FilterSpec::Rl {
                    kind, transforms, ..
                },
                ConfigFile::Rl(c),
            ) => FilterSpec::Rl {
                kind,
                config: c.clone(),
                transforms,
            },
            (FilterSpec::Eskf { transforms, .. }, ConfigFile::Eskf(c)) => FilterSpec::Eskf {
                config: c.clone(),
                transforms,
            },
            (spec, _) => spec,
        }
    }

    /// The rl parameters, for the parts of a replay that only rl's filters have (navsat).
    pub fn rl_config_mut(&mut self) -> Option<&mut FilterConfig> {
        match self {
            FilterSpec::Rl { config, .. } => Some(config),
            _ => None,
        }
    }

    /// The topic the filter reads GNSS fixes on itself, when it fuses GNSS (an rl filter's
    /// GNSS input is one of its configured sensors, fed by navsat or recorded odometry).
    pub fn gnss_topic(&self) -> Option<String> {
        match self {
            FilterSpec::Eskf { config, .. } => {
                config.sensors.gnss.then(|| config.topics.gnss.clone())
            }
            FilterSpec::Plain { config, .. } => config.gnss_topic.clone(),
            FilterSpec::Rl { .. } => None,
        }
    }

    /// This spec with `tfs` added to its static transforms.
    pub fn with_transforms(mut self, tfs: &[TransformStamped]) -> FilterSpec {
        match &mut self {
            FilterSpec::Rl { transforms, .. }
            | FilterSpec::Eskf { transforms, .. }
            | FilterSpec::Plain { transforms, .. } => transforms.extend_from_slice(tfs),
        }
        self
    }

    /// Sets the topic a filter that reads GNSS fixes itself reads them on.
    pub fn set_gnss_topic(&mut self, topic: &str) {
        match self {
            FilterSpec::Eskf { config, .. } => config.topics.gnss = topic.to_string(),
            FilterSpec::Plain { config, .. } if config.gnss_topic.is_some() => {
                config.gnss_topic = Some(topic.to_string())
            }
            _ => {}
        }
    }

    /// The frames, publication rate and outputs a live node runs this filter with: the rl
    /// parameters of the EKF and the UKF, rl's defaults for the others.
    pub fn node_settings(&self) -> FilterConfig {
        self.rl_config().cloned().unwrap_or_default()
    }

    /// The rl parameters, when this is an rl filter.
    pub fn rl_config(&self) -> Option<&FilterConfig> {
        match self {
            FilterSpec::Rl { config, .. } => Some(config),
            _ => None,
        }
    }

    /// The static transforms the filter starts with, held together (the ESKF file's
    /// `frames.transforms`, then the spec's, named `--tf`): a transform contradicting another
    /// is refused naming both ([`GivenTransforms`]).
    pub fn check_transforms(&self) -> Result<(), SpecError> {
        let (mut given, transforms) = match self {
            FilterSpec::Eskf { config, transforms } => (
                config
                    .given_transforms()
                    .map_err(|e| SpecError(e.to_string()))?,
                transforms,
            ),
            FilterSpec::Rl { transforms, .. } | FilterSpec::Plain { transforms, .. } => {
                (GivenTransforms::new(), transforms)
            }
        };
        for t in transforms {
            given
                .add(format!("--tf \"{}\"", crate::frames::describe(t)), t)
                .map_err(SpecError)?;
        }
        Ok(())
    }

    /// Builds the estimator.
    pub fn build(&self) -> Result<Box<dyn Estimator>, SpecError> {
        self.check_transforms()?;
        Ok(match self {
            FilterSpec::Rl {
                kind,
                config,
                transforms,
            } => Box::new(
                Node::new((**config).clone(), *kind, transforms)
                    .map_err(|e| SpecError(e.to_string()))?,
            ),
            FilterSpec::Eskf { config, transforms } => {
                config.validate().map_err(|e| SpecError(e.to_string()))?;
                let mut node = EskfNode::new((**config).clone());
                for t in transforms {
                    node.add_transform(t).map_err(|e| {
                        SpecError(format!(
                            "--tf \"{} {}\": {e}",
                            t.header.frame_id, t.child_frame_id
                        ))
                    })?;
                }
                Box::new(crate::eskf::EskfEstimator::new(node))
            }
            FilterSpec::Plain { config, transforms } => Box::new(
                PlainIntegrator::new((**config).clone(), transforms)
                    .map_err(|e| SpecError(e.to_string()))?,
            ),
        })
    }
}

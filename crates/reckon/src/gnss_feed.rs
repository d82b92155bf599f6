//! The GNSS side of a replay, between the recording and a filter: outage windows
//! (`--gnss-outage START:END`, seconds from the first record) that withhold GNSS messages, and
//! for NavSatFix topics the navsat_transform node (`reckon_filter::navsat`) that turns fixes into
//! the `odometry/gps` messages an rl EKF/UKF fuses, fed back with the filter's own output.

use anyhow::{Context, bail};
use reckon_core::msg::{Message, Record};
use reckon_filter::navsat::{Heading, Navsat, NavsatConfig, Projection};
use reckon_filter::{Estimate, FilterConfig};
use std::path::Path;

/// GNSS outage windows, seconds from the recording's first record, half-open [start, end).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outages {
    /// The windows `(start, end)`, s from the first record.
    pub windows: Vec<(f64, f64)>,
    start_ns: Option<i64>,
    /// GNSS messages withheld so far.
    pub withheld: u64,
}

impl Outages {
    /// Parses the `START:END` values of `--gnss-outage`.
    pub fn parse(values: &[String]) -> anyhow::Result<Outages> {
        Self::parse_flag("--gnss-outage", values)
    }

    /// Parses `START:END` values given with `flag` (named in errors); times as
    /// `reckon_core::limits` bounds them.
    pub fn parse_flag(flag: &str, values: &[String]) -> anyhow::Result<Outages> {
        let mut windows = Vec::new();
        for v in values {
            let (a, b) = v
                .split_once(':')
                .with_context(|| format!("{flag} {v}: expected START:END (seconds)"))?;
            let parse = |s: &str| -> anyhow::Result<f64> {
                let x: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| anyhow::anyhow!("{flag} {v}: '{s}' is not a number of seconds"))?;
                Ok(reckon_core::limits::span_s(&format!("{flag} {v}"), x)?)
            };
            let (s, e) = (parse(a)?, parse(b)?);
            if e <= s {
                bail!("{flag} {v}: END must be after START");
            }
            windows.push((s, e));
        }
        Ok(Outages::from_windows(windows))
    }

    /// Outages of windows already checked (`(start, end)`, s from the first record,
    /// start < end), none withheld yet.
    pub fn from_windows(windows: Vec<(f64, f64)>) -> Outages {
        Outages {
            windows,
            start_ns: None,
            withheld: 0,
        }
    }

    /// Notes the clock (every record passes here first) and returns the seconds since the
    /// first record.
    pub fn observe(&mut self, log_time_ns: i64) -> f64 {
        let start = *self.start_ns.get_or_insert(log_time_ns);
        (log_time_ns - start) as f64 * 1e-9
    }

    /// Whether `t` (s from the start) lies in a window.
    pub fn covers(&self, t: f64) -> bool {
        self.windows.iter().any(|(s, e)| t >= *s && t < *e)
    }

    /// Notes the clock and says whether `rec` is a GNSS message (on `gnss_topic`) to withhold
    /// (counted). The record filter every replay loop applies, whatever the filter.
    pub fn withhold(&mut self, rec: &Record, gnss_topic: &str) -> bool {
        let t = self.observe(rec.log_time_ns);
        let w = same_topic(&rec.topic, gnss_topic) && self.covers(t);
        if w {
            self.withheld += 1;
        }
        w
    }
}

/// Topic names compared without a leading `/`.
pub fn same_topic(a: &str, b: &str) -> bool {
    a.trim_start_matches('/') == b.trim_start_matches('/')
}

/// Whether a type name is sensor_msgs/NavSatFix (ROS 1 or ROS 2 spelling).
pub fn is_navsat_type(t: &str) -> bool {
    t.ends_with("NavSatFix")
}

/// navsat_transform fed from the recording and the filter.
pub struct NavsatFeed {
    /// The navsat_transform node.
    pub navsat: Navsat,
    /// The recording's sensor_msgs/NavSatFix topic navsat reads.
    pub fix_topic: String,
    /// The IMU topic navsat reads when its heading comes from the IMU (empty: none).
    pub imu_topic: String,
    /// The filter's input topic navsat's nav_msgs/Odometry outputs are published on.
    pub out_topic: String,
}

impl NavsatFeed {
    /// navsat's outputs due by log time `t_ns`, as records on its output topic at `t_ns`.
    fn advance(&mut self, t_ns: i64, made: &mut Vec<Record>) {
        for o in self.navsat.advance(t_ns) {
            made.push(Record {
                topic: self.out_topic.clone(),
                log_time_ns: t_ns,
                msg: Message::Odometry(Box::new(o)),
            });
        }
    }
}

/// What stands between the recording and the filter.
pub struct GnssFeed {
    /// The outage windows and the count of messages they withheld.
    pub outages: Outages,
    /// The GNSS topic (NavSatFix or Odometry) that outages apply to.
    pub gnss_topic: Option<String>,
    /// navsat_transform, when the GNSS topic carries NavSatFix fixes for an rl filter.
    pub navsat: Option<NavsatFeed>,
}

/// The topic in `cfg` that reads navsat's output: one named `odometry/gps` (any namespace),
/// else the first odometry input whose name mentions gps.
pub fn navsat_output_topic(cfg: &FilterConfig) -> Option<String> {
    let key = |t: &str| t.trim_start_matches('/').to_string();
    cfg.sensors
        .iter()
        .find(|s| key(&s.topic) == "odometry/gps" || s.topic.ends_with("/odometry/gps"))
        .or_else(|| {
            cfg.sensors
                .iter()
                .find(|s| s.kind == reckon_filter::SensorKind::Odom && s.topic.contains("gps"))
        })
        .map(|s| s.topic.clone())
}

/// navsat settings for a `+gnss` preset fed NavSatFix: local ENU about the first good fix,
/// heading from the course over ground after 20 m of fixes (presets have no world-referenced
/// heading), z = 0 in two_d_mode.
pub fn preset_navsat_config(cfg: &FilterConfig) -> NavsatConfig {
    NavsatConfig {
        frequency_hz: cfg.frequency.max(1.0),
        heading: Heading::CourseOverGround {
            min_distance_m: 20.0,
        },
        projection: Projection::LocalEnu,
        zero_altitude: cfg.two_d_mode,
        ..NavsatConfig::default()
    }
}

impl GnssFeed {
    /// Routes one recorded record: navsat outputs due by its log time go to `made` (cleared
    /// first), and the result says whether the record itself goes to the filter after them
    /// (not when it is a withheld or consumed GNSS message). [`GnssFeed::inputs`] gives both
    /// in order; the record is never copied.
    pub fn route(&mut self, rec: &Record, made: &mut Vec<Record>) -> bool {
        made.clear();
        let withheld = match self.gnss_topic.as_deref() {
            Some(g) => self.outages.withhold(rec, g),
            None => {
                self.outages.observe(rec.log_time_ns);
                false
            }
        };
        let Some(feed) = self.navsat.as_mut() else {
            return !withheld;
        };
        let mut consumed = false;
        match &rec.msg {
            Message::NavSatFix(f) if same_topic(&rec.topic, &feed.fix_topic) => {
                consumed = true;
                if !withheld {
                    feed.navsat.on_fix(f);
                }
            }
            Message::Imu(i) if same_topic(&rec.topic, &feed.imu_topic) => feed.navsat.on_imu(i),
            Message::Tf(v) if rec.topic.ends_with("tf_static") => {
                for t in v {
                    let _ = feed.navsat.add_transform(t);
                }
            }
            _ => {}
        }
        feed.advance(rec.log_time_ns, made);
        !consumed && !withheld
    }

    /// A message passed over unread at log time `t_ns`: the clock moves (outage windows count
    /// from the first message, navsat publishes what is due); its outputs go to `made`.
    pub fn tick(&mut self, t_ns: i64, made: &mut Vec<Record>) {
        made.clear();
        self.outages.observe(t_ns);
        if let Some(feed) = self.navsat.as_mut() {
            feed.advance(t_ns, made);
        }
    }

    /// Whether records on `topic` matter to the feed (GNSS, navsat's fix and IMU, transforms).
    pub fn wants(&self) -> impl Fn(&str) -> bool + Send + Sync + 'static {
        let mut topics: Vec<String> = self.gnss_topic.iter().cloned().collect();
        if let Some(n) = &self.navsat {
            topics.push(n.fix_topic.clone());
            topics.push(n.imu_topic.clone());
        }
        move |t: &str| t.ends_with("tf_static") || topics.iter().any(|g| same_topic(t, g))
    }

    /// The records the filter gets for `rec`, in order: what [`GnssFeed::route`] made, then
    /// `rec` itself when it passes.
    pub fn inputs<'a>(
        made: &'a [Record],
        rec: &'a Record,
        pass: bool,
    ) -> impl Iterator<Item = &'a Record> {
        made.iter().chain(pass.then_some(rec))
    }

    /// Hands navsat the filter's output (rl's `odometry/filtered` input).
    pub fn estimate(&mut self, e: &Estimate, frames: &(String, String)) {
        if let Some(feed) = self.navsat.as_mut() {
            feed.navsat
                .on_odometry(&crate::fuse::estimate_to_odometry_in(
                    e, &frames.0, &frames.1,
                ));
        }
    }

    /// Lines for stderr: withheld messages, navsat skips and warnings.
    pub fn report(&self) -> Vec<String> {
        let mut lines = Vec::new();
        if !self.outages.windows.is_empty() {
            lines.push(format!(
                "GNSS outages withheld {} message(s) on {}",
                self.outages.withheld,
                self.gnss_topic.as_deref().unwrap_or("(no GNSS topic)")
            ));
        }
        if let Some(feed) = &self.navsat {
            let c = feed.navsat.counts();
            let skipped: u64 = c.skipped.values().sum();
            let report = crate::gnss::SkipReport {
                total: c.fixes,
                skipped,
                reasons: c.skipped.clone(),
            };
            if let Some(m) = report.message(
                &feed.fix_topic,
                "fixes without a fix (status < 0) or with bad values are never fused; check \
                 the receiver, the datum and --datum",
            ) {
                lines.push(m);
            }
            if c.unknown_covariance > 0 {
                lines.push(format!(
                    "{}: {} fix(es) have covariance type UNKNOWN: fused with σ = {} m \
                     horizontally, {} m vertically",
                    feed.fix_topic,
                    c.unknown_covariance,
                    reckon_core::geodesy::UNKNOWN_FIX_SIGMA_HORIZONTAL_M,
                    reckon_core::geodesy::UNKNOWN_FIX_SIGMA_VERTICAL_M
                ));
            }
            if c.fixes > 0 && feed.navsat.transform().is_none() {
                lines.push(format!(
                    "{}: navsat never computed its transform (it needs a good fix, the \
                     filter's output and a heading: {:?}); no GNSS was fused",
                    feed.fix_topic,
                    feed.navsat.config().heading
                ));
            }
            lines.extend(feed.navsat.warnings().iter().cloned());
        }
        lines
    }

    /// JSON summary of the GNSS side.
    pub fn json(&self) -> serde_json::Value {
        let mut j = serde_json::json!({});
        if !self.outages.windows.is_empty() {
            j["outages"] = serde_json::json!(self.outages.windows);
            j["withheld"] = serde_json::json!(self.outages.withheld);
        }
        if let Some(feed) = &self.navsat {
            let c = feed.navsat.counts();
            j["navsat"] = serde_json::json!({
                "fix_topic": feed.fix_topic,
                "output_topic": feed.out_topic,
                "fixes": c.fixes,
                "published": c.published,
                "skipped": c.skipped,
                "unknown_covariance": c.unknown_covariance,
                "transform": feed.navsat.transform().map(|t| serde_json::json!({
                    "yaw": t.yaw, "x": t.translation.x, "y": t.translation.y, "z": t.translation.z
                })),
            });
        }
        j
    }
}

/// Builds the GNSS side of an rl-filter replay from the `fuse` flags, adjusting `config` (a
/// preset's GNSS input topic). Returns the feed and warnings.
pub fn build_feed(
    args: &crate::fuse::FuseOptions,
    spec: &mut reckon_filter::FilterSpec,
    tfs: &[reckon_core::msg::TransformStamped],
    source: &crate::replay::Source,
) -> anyhow::Result<(GnssFeed, Vec<String>)> {
    let outages = Outages::parse(&args.gnss_outage)?;
    let name = spec.name();
    let Some(config) = spec.rl_config_mut() else {
        // filters that read GNSS themselves: only the outages apply
        if let Some(n) = &args.navsat {
            bail!(
                "--navsat {}: navsat_transform parameters are for the rl filters (ekf, ukf); \
                 the {name} reads NavSatFix fixes itself",
                n.display()
            );
        }
        let gnss_topic = spec.gnss_topic();
        if gnss_topic.is_none() {
            if let Some(t) = &args.gnss_topic {
                bail!("--gnss-topic {t}: the {name} as configured fuses no GNSS");
            }
            if !outages.windows.is_empty() {
                bail!("--gnss-outage: the {name} as configured fuses no GNSS to withhold");
            }
        }
        return Ok((
            GnssFeed {
                outages,
                gnss_topic,
                navsat: None,
            },
            Vec::new(),
        ));
    };
    if let Some(path) = &args.navsat {
        let (feed, warnings) = navsat_file_feed(path, args.gnss_topic.clone(), config, tfs)?;
        require_listed(source, &feed.fix_topic, args.gnss_topic.is_some())?;
        return Ok((
            GnssFeed {
                outages,
                gnss_topic: Some(feed.fix_topic.clone()),
                navsat: Some(feed),
            },
            warnings,
        ));
    }
    let Some(topic) = args.gnss_topic.clone() else {
        // outages apply to the configured GNSS input, if any
        let gnss_topic = if args.setup.sensors.is_some_and(|s| s.gnss) {
            Some(reckon_core::msg::topics::GPS.to_string())
        } else {
            navsat_output_topic(config)
        };
        if !outages.windows.is_empty() && gnss_topic.is_none() {
            bail!(
                "--gnss-outage: the {name} as configured{} has no GNSS input to withhold (none \
                 named odometry/gps or with gps in its name; its inputs: {}): name the GNSS \
                 input with --gnss-topic",
                args.setup
                    .config
                    .as_ref()
                    .map_or(String::new(), |p| format!(" by {}", p.display())),
                input_list(config)
            );
        }
        return Ok((
            GnssFeed {
                outages,
                gnss_topic,
                navsat: None,
            },
            Vec::new(),
        ));
    };
    let navsat = recorded_gnss_feed(args, config, tfs, source, &topic)?;
    Ok((
        GnssFeed {
            outages,
            gnss_topic: Some(topic),
            navsat,
        },
        Vec::new(),
    ))
}

/// The frame graph of the `--tf` transforms.
fn frame_graph(
    tfs: &[reckon_core::msg::TransformStamped],
) -> anyhow::Result<reckon_filter::frames::FrameGraph> {
    let mut g = reckon_filter::frames::FrameGraph::new();
    for t in tfs {
        g.insert(t).map_err(|e| anyhow::anyhow!("--tf: {e}"))?;
    }
    Ok(g)
}

/// Refuses a fix topic the recording's index does not list (a recording whose container lists
/// no topics up front is not checked): navsat would wait for fixes that never come.
fn require_listed(source: &crate::replay::Source, topic: &str, given: bool) -> anyhow::Result<()> {
    let input = source.path();
    let listed: Vec<String> = source.listed().iter().map(|t| t.topic.clone()).collect();
    if listed.is_empty() || listed.iter().any(|t| same_topic(t, topic)) {
        return Ok(());
    }
    let fixes: Vec<&String> = listed
        .iter()
        .filter(|t| t.contains("fix") || t.contains("gps"))
        .collect();
    bail!(
        "--navsat: {} has no fix topic {topic}{} ({}); give the recording's NavSatFix topic with \
         --gnss-topic",
        input.display(),
        if given {
            ""
        } else {
            " (navsat_transform's default)"
        },
        if fixes.is_empty() {
            "see `reckon info` for its topics".to_string()
        } else {
            format!(
                "it has {}",
                fixes
                    .iter()
                    .map(|t| t.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
}

/// `--navsat FILE`: navsat_transform with the file's rl parameters, and the file's warnings.
fn navsat_file_feed(
    path: &Path,
    fix_topic: Option<String>,
    config: &FilterConfig,
    tfs: &[reckon_core::msg::TransformStamped],
) -> anyhow::Result<(NavsatFeed, Vec<String>)> {
    let text = reckon_io::text_in::read_text(
        path,
        "navsat parameter",
        reckon_io::text_in::MAX_CONFIG_BYTES,
    )
    .with_context(|| format!("cannot read navsat parameters {}", path.display()))?;
    let (ncfg, w) = NavsatConfig::from_rl_yaml(&text, None)
        .with_context(|| format!("navsat parameters {}", path.display()))?;
    let warnings = w
        .into_iter()
        .map(|w| format!("{}: {w}", path.display()))
        .collect();
    let out_topic = navsat_output_topic(config).with_context(|| {
        format!(
            "--navsat {}: the filter configuration has no input for navsat's output: add \
             e.g. odom1: odometry/gps with odom1_config x, y (rl's usual set-up)",
            path.display()
        )
    })?;
    let feed = NavsatFeed {
        navsat: Navsat::new(ncfg, frame_graph(tfs)?),
        fix_topic: fix_topic.unwrap_or_else(|| "gps/fix".into()),
        imu_topic: "imu/data".into(),
        out_topic,
    };
    Ok((feed, warnings))
}

/// `--gnss-topic` alone: a preset navsat for NavSatFix; for Odometry none (preset input renamed).
fn recorded_gnss_feed(
    args: &crate::fuse::FuseOptions,
    config: &mut FilterConfig,
    tfs: &[reckon_core::msg::TransformStamped],
    source: &crate::replay::Source,
    topic: &str,
) -> anyhow::Result<Option<NavsatFeed>> {
    let preset_gps = reckon_core::msg::topics::GPS;
    let preset_has_gnss = args.setup.sensors.is_some_and(|s| s.gnss);
    let kind = source.topic_type(topic)?.with_context(|| {
        format!(
            "--gnss-topic {topic}: {} has no such topic",
            args.input.display()
        )
    })?;
    if is_navsat_type(&kind) {
        if args.setup.config.is_some() {
            bail!(
                "--gnss-topic {topic} carries NavSatFix: with an rl --config give its \
                 navsat_transform parameters too (--navsat navsat.yaml), as rl needs them"
            );
        }
        if !preset_has_gnss {
            bail!("--gnss-topic {topic}: the sensor set has no +gnss");
        }
        return Ok(Some(NavsatFeed {
            navsat: Navsat::new(preset_navsat_config(config), frame_graph(tfs)?),
            fix_topic: topic.to_string(),
            imu_topic: String::new(),
            out_topic: preset_gps.to_string(),
        }));
    }
    if !kind.contains("Odometry") {
        bail!(
            "--gnss-topic {topic} carries {kind}: expected nav_msgs/Odometry or sensor_msgs/NavSatFix"
        );
    }
    if preset_has_gnss {
        for s in config.sensors.iter_mut().filter(|s| s.topic == preset_gps) {
            s.topic = topic.to_string();
        }
    } else if args.setup.sensors.is_some() {
        bail!("--gnss-topic {topic}: the sensor set has no +gnss");
    } else if !config.sensors.iter().any(|s| same_topic(&s.topic, topic)) {
        // the rl file reads what it names: a topic it does not read is neither fused nor
        // withheld from it
        bail!(
            "--gnss-topic {topic}: the rl configuration{} has no input on {topic} (its inputs: \
             {}); give the topic of its GNSS input, or add one (e.g. odom1: {topic})",
            args.setup
                .config
                .as_ref()
                .map_or(String::new(), |p| format!(" {}", p.display())),
            input_list(config)
        );
    }
    Ok(None)
}

/// An rl configuration's inputs as `odom0 /odometry/wheel, imu0 /imu/data`.
fn input_list(config: &FilterConfig) -> String {
    if config.sensors.is_empty() {
        return "none".into();
    }
    config
        .sensors
        .iter()
        .map(|s| format!("{} {}", s.name(), s.topic))
        .collect::<Vec<_>>()
        .join(", ")
}

//! `reckon inspect REC`: what a recording can support — per topic rate, jitter, gaps and
//! which fields carry information; rests; the IMU mount; time offsets between streams; the
//! vehicle kind; GNSS quality; what each filter can estimate — and, on request, an ESKF TOML
//! and a robot_localization YAML that fuse only what was measured. The analysis is
//! `reckon_inspect`; this module parses the flags and writes the outputs.

use anyhow::{Context, bail};
use std::path::PathBuf;

/// Say what a recording can support, and write filter files that use only what it measures.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub(crate) input: PathBuf,
    /// Print one JSON object on stdout instead of the text report.
    #[arg(long)]
    pub(crate) json: bool,
    /// Write a complete, commented ESKF TOML for this recording (`reckon fuse --filter eskf
    /// --config FILE`).
    #[arg(long, value_name = "eskf.toml")]
    pub(crate) emit_config: Option<PathBuf>,
    /// Write a robot_localization YAML fusing only the measured fields (`reckon fuse
    /// --config FILE`).
    #[arg(long, value_name = "ekf.yaml")]
    pub(crate) emit_rl: Option<PathBuf>,
    /// Write the ESKF file for dead reckoning: GNSS off, and what only GNSS observes frozen.
    #[arg(long)]
    pub(crate) without_gnss: bool,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (metres, radians), added to the
    /// recording's /tf_static and /tf; for the same pair of frames it is used instead of the
    /// recorded one (said on stderr when the two differ). Repeatable.
    #[arg(long = "tf", value_name = "\"PARENT CHILD X Y Z ROLL PITCH YAW\"")]
    pub(crate) tf: Vec<String>,
    /// Rename a topic while reading, ROS style: `--remap /wheel/odom:=/odometry/wheel`.
    /// Repeatable.
    #[arg(long = "remap", value_name = "FROM:=TO")]
    pub(crate) remap: Vec<String>,
    /// The GNSS topic (sensor_msgs/NavSatFix or nav_msgs/Odometry); default: /gps/fix, else
    /// the NavSatFix topic with the most messages, else /odometry/gps.
    #[arg(long)]
    pub(crate) gnss_topic: Option<String>,
    /// The wheel-odometry topic; default: /odometry/wheel, else the odometry or twist topic
    /// with the most messages that is not GNSS or ground truth.
    #[arg(long)]
    pub(crate) wheel_topic: Option<String>,
    /// The IMU topic; default: /imu, else the IMU topic with the most messages.
    #[arg(long)]
    pub(crate) imu_topic: Option<String>,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    if !args.input.exists() {
        bail!("{}: no such file or folder", args.input.display());
    }
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(&args.input);
    if let Some(p) = &args.emit_config {
        outputs.claim("--emit-config", p)?;
    }
    if let Some(p) = &args.emit_rl {
        outputs.claim("--emit-rl", p)?;
    }
    let tfs = crate::setup::parse_tfs(&args.tf)?;
    let map = crate::setup::topic_map(&args.remap)?;
    let options = reckon_inspect::Options {
        tfs,
        tf_strings: args.tf.clone(),
        gnss_topic: args.gnss_topic.clone(),
        wheel_topic: args.wheel_topic.clone(),
        imu_topic: args.imu_topic.clone(),
        ..Default::default()
    };
    // the errors name the file and the cause; keep anyhow from repeating the cause
    let mut tf = crate::setup::TfPrecedence::new("reckon inspect", &options.tfs);
    let report =
        reckon_inspect::inspect_screened(&args.input, map, &options, |g| tf.screen_gathered(g))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(p) = &args.emit_config {
        let text = reckon_inspect::emit::eskf_toml(&report, !args.without_gnss)
            .map_err(|e| anyhow::Error::new(super::Internal(e.to_string())))?;
        outputs
            .write(p, text.as_bytes())
            .with_context(|| format!("--emit-config {}", p.display()))?;
    }
    if let Some(p) = &args.emit_rl {
        let text = match reckon_inspect::emit::rl_yaml(&report) {
            Ok(t) => t,
            Err(e @ reckon_inspect::emit::EmitError::NothingToFuse(_)) => {
                bail!("--emit-rl {}: {e}", p.display())
            }
            Err(e) => return Err(anyhow::Error::new(super::Internal(e.to_string()))),
        };
        outputs
            .write(p, text.as_bytes())
            .with_context(|| format!("--emit-rl {}", p.display()))?;
    }
    // the emitted files appear once standard output was written
    let text = if args.json {
        serde_json::to_string(&report)? + "\n"
    } else {
        report.to_text()
    };
    outputs.finish(&text)
}

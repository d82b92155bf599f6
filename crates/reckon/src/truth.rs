//! The ground-truth metrics `fuse --json` adds when the recording carries truth: estimates
//! and truth poses collected during the replay, evaluated at the end as `eval` does.

use crate::spill::TempFilesOrMemory;
use anyhow::{Context, anyhow};
use nalgebra::{Isometry3, Translation3};
use reckon_core::msg::{Message, Record};
use reckon_core::rotation::normalize_quat;
use reckon_eval::{EvalError, EvalOptions, PositionYawCovariance, StreamedEvaluation};
use reckon_filter::Estimate;

/// Collects estimates and ground truth during a replay — only when the metrics are shown
/// (`--json`) and the recording has the truth topic, so any other replay passes over the truth
/// records undecoded. Both go to temporary files as they come and are evaluated at the end
/// ([`StreamedEvaluation`]), so the metrics of a recording of any length take constant memory.
pub struct TruthCollector {
    input: std::path::PathBuf,
    topic: String,
    eval: Option<StreamedEvaluation>,
    stores: TempFilesOrMemory,
    /// The first failure to store a row (reported by [`TruthCollector::metrics`]).
    failed: Option<EvalError>,
}

impl TruthCollector {
    pub fn new(source: &crate::replay::Source, topic: &str, shown: bool) -> anyhow::Result<Self> {
        let input = source.path();
        let mut stores = TempFilesOrMemory::new();
        let eval = if shown && source.has_topic(topic) {
            Some(StreamedEvaluation::new(&mut stores, true)?)
        } else {
            None
        };
        Ok(TruthCollector {
            input: input.to_path_buf(),
            topic: topic.to_string(),
            eval,
            stores,
            failed: None,
        })
    }

    /// The truth topic while collecting: the replay must read it.
    pub fn topic(&self) -> Option<&str> {
        self.eval.is_some().then_some(self.topic.as_str())
    }

    fn keep(&mut self, r: Result<(), EvalError>) {
        if let Err(e) = r
            && self.failed.is_none()
        {
            self.failed = Some(e);
        }
    }

    pub fn add_record(&mut self, rec: &Record) {
        let Some(eval) = self.eval.as_mut() else {
            return;
        };
        if rec.topic != self.topic {
            return;
        }
        if let Message::Odometry(o) = &rec.msg
            && let Some(q) = normalize_quat(&o.pose.pose.orientation)
        {
            let pose = Isometry3::from_parts(Translation3::from(o.pose.pose.position), q);
            let r = eval.push_truth(reckon_core::time::ns_to_s(o.header.stamp_ns), &pose);
            self.keep(r);
        }
    }

    pub fn add_estimate(&mut self, e: &Estimate) {
        let Some(eval) = self.eval.as_mut() else {
            return;
        };
        let pose = Isometry3::from_parts(Translation3::from(e.position()), e.orientation());
        let cov = PositionYawCovariance::from_fn6(|i, j| e.covariance[(i, j)]);
        let r = eval.push_estimate(reckon_core::time::ns_to_s(e.stamp_ns), &pose, Some(&cov));
        self.keep(r);
    }

    /// `eval --json`-style metrics (evo defaults, drift at 5/30/60 s), or `None` without truth.
    pub fn metrics(mut self) -> anyhow::Result<Option<serde_json::Value>> {
        let Some(eval) = self.eval else {
            return Ok(None);
        };
        let whose = format!("{}: truth topic {}", self.input.display(), self.topic);
        if let Some(e) = self.failed {
            return Err(anyhow!("metrics against {whose}: {e}"));
        }
        if eval.truths() == 0 || eval.estimates() == 0 {
            return Ok(None);
        }
        let m = eval
            .finish(&mut self.stores, &EvalOptions::default())
            .with_context(|| format!("metrics against {whose}"))?;
        Ok(Some(serde_json::to_value(m)?))
    }
}

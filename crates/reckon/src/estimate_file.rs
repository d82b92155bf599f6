//! The files `reckon fuse -o` writes the estimates to, while streaming, one pose per stamp:
//! `/odometry/filtered` in an MCAP, a CSV of the state and its variances, or a TUM trajectory.
//! Used by `reckon fuse` and by the Python package's `Trajectory.write`.

use crate::fuse::estimate_to_odometry_in;
use anyhow::{Context, bail};
use reckon_core::msg::{Message, Record};
use reckon_filter::state::Estimate;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file the estimates are written to while streaming.
pub enum EstimateFile {
    /// `/odometry/filtered` as nav_msgs/Odometry.
    Mcap(Box<reckon_io::McapWriter>),
    /// The state and its variances, one row per estimate (the file and its path).
    Csv(reckon_io::AtomicFile, PathBuf),
    /// A TUM trajectory, written on a second thread.
    Tum(Box<crate::tum_behind::TumBehind>),
}

const CSV_HEADER: &str = "t,x,y,z,qx,qy,qz,qw,roll,pitch,yaw,vx,vy,vz,vroll,vpitch,vyaw,ax,ay,az,\
var_x,var_y,var_z,var_roll,var_pitch,var_yaw,var_vx,var_vy,var_vz,cov_xy,h95_m\n";

/// χ²₂ at 95 %: the horizontal 95 % bound is the ellipse's major semi-axis `√(5.991 λ_max)`.
const CHI2_2_95: f64 = 5.991464547107979;

/// The radius of the horizontal 95 % bound of a position covariance `[[a, b], [b, c]]`: the
/// major semi-axis of its 95 % ellipse (NaN without a covariance).
pub fn horizontal_bound_95(a: f64, b: f64, c: f64) -> f64 {
    let lambda_max = 0.5 * (a + c) + (0.25 * (a - c).powi(2) + b * b).sqrt();
    (CHI2_2_95 * lambda_max).sqrt()
}

/// One CSV row: the TUM pose, the rest of the state, the state variances, the x–y covariance
/// and the horizontal 95 % bound (`CSV_HEADER`).
fn write_csv_row(f: &mut impl Write, e: &Estimate) -> std::io::Result<()> {
    let s = &e.state;
    let q = *reckon_core::rotation::quat_from_rpy(s[3], s[4], s[5]).quaternion();
    write!(
        f,
        "{},{},{},{},{},{},{},{}",
        reckon_core::time::Seconds(e.stamp_ns),
        s[0],
        s[1],
        s[2],
        q.i,
        q.j,
        q.k,
        q.w
    )?;
    for i in 3..15 {
        write!(f, ",{}", s[i])?;
    }
    for i in 0..9 {
        write!(f, ",{}", e.covariance[(i, i)])?;
    }
    let c = &e.covariance;
    write!(
        f,
        ",{},{}",
        c[(0, 1)],
        horizontal_bound_95(c[(0, 0)], c[(0, 1)], c[(1, 1)])
    )?;
    f.write_all(b"\n")
}

impl EstimateFile {
    /// Whether the file holds poses only (no covariance, no twist).
    pub fn poses_only(&self) -> bool {
        matches!(self, EstimateFile::Tum(_))
    }

    /// A file by the extension of `path`: .mcap, .csv, .tum or .txt (the error names `-o`).
    pub fn create(path: &Path) -> anyhow::Result<EstimateFile> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        Ok(match ext.as_str() {
            "mcap" => EstimateFile::Mcap(Box::new(reckon_io::McapWriter::create(path)?)),
            "csv" => {
                let mut f = reckon_io::AtomicFile::create(path)?;
                f.write_all(CSV_HEADER.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
                EstimateFile::Csv(f, path.to_path_buf())
            }
            "tum" | "txt" => {
                let w = reckon_io::csv_io::TumWriter::create(path)?;
                let behind = crate::tum_behind::TumBehind::new(w)
                    .with_context(|| format!("-o {}: starting its writer", path.display()))?;
                EstimateFile::Tum(Box::new(behind))
            }
            _ => bail!(
                "-o {}: unknown output format '{ext}' (expected .mcap, .csv or .tum)",
                path.display()
            ),
        })
    }

    /// Writes one estimate (`frames`: world and child frame of the MCAP odometry).
    pub fn write(&mut self, e: &Estimate, frames: &(String, String)) -> anyhow::Result<()> {
        match self {
            EstimateFile::Mcap(w) => {
                let rec = Record {
                    topic: reckon_core::msg::topics::FILTERED.to_string(),
                    log_time_ns: e.stamp_ns,
                    msg: Message::Odometry(Box::new(estimate_to_odometry_in(
                        e, &frames.0, &frames.1,
                    ))),
                };
                w.write(&rec)?;
            }
            EstimateFile::Csv(f, path) => {
                write_csv_row(f, e).with_context(|| format!("writing {}", path.display()))?;
            }
            EstimateFile::Tum(w) => {
                let s = &e.state;
                w.write(e.stamp_ns, [s[0], s[1], s[2], s[3], s[4], s[5]])?;
            }
        }
        Ok(())
    }

    /// Completes the file, not yet renamed into place: `commit` it, or keep it with the
    /// command's other outputs (`reckon fuse` renames them together once stdout was written).
    pub fn finish(self) -> anyhow::Result<reckon_io::AtomicFile> {
        Ok(match self {
            EstimateFile::Mcap(w) => w.finish_uncommitted()?,
            EstimateFile::Csv(f, _) => f,
            EstimateFile::Tum(w) => w.finish()?.into_uncommitted(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle of σ 1 m: √5.991 = 2.448 m. The ellipse diag(4, 1) rotated by 45° (a = c = 2.5,
    /// b = 1.5) has λ_max = 4: 2√5.991 = 4.895 m.
    #[test]
    fn issue30_the_horizontal_95_bound_is_the_major_semi_axis() {
        assert!((horizontal_bound_95(1.0, 0.0, 1.0) - 2.447_746_83).abs() < 1e-8);
        assert!((horizontal_bound_95(2.5, 1.5, 2.5) - 4.895_493_66).abs() < 1e-8);
        assert!(horizontal_bound_95(f64::NAN, f64::NAN, f64::NAN).is_nan());
    }
}

//! Reading trajectories from text: TUM, KITTI and dead-reckoning increments CSV.
//!
//! All parsers take `&str` (the caller reads the file) and report errors with the 1-based line
//! number and the offending value.
//!
//! - **TUM** (`t x y z qx qy qz qw`, one pose a line, `#` comments; Sturm et al., IROS 2012).
//!   Separators: spaces, tabs or commas. The quaternion is normalised, as evo does.
//! - **KITTI** (12 numbers a line: the 3×4 matrix `[R | t]` of `world_from_camera` in
//!   row-major order). There are no stamps: the stamp of pose *k* is *k* (seconds), so two KITTI
//!   files associate index by index. `R` is projected onto SO(3) (nearest rotation).
//! - **Increments CSV** (`t,delta_distance_m,delta_heading_rad`, header optional): planar dead
//!   reckoning steps, integrated by [`integrate_increments`] as
//!   `x += d·cos θ; y += d·sin θ; θ += dθ` (translate along the old heading, then turn), which is
//!   how the Plaza data set (Djugash et al. 2009) defines them.
//!
//! [`detect_format`] looks at the first data line: 8 numbers → TUM, 12 → KITTI, 3 (or a header
//! naming `delta_distance`) → increments.

use crate::{EvalError, Trajectory};
use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion};
use reckon_core::limits;
use reckon_core::rotation::{normalize_quat, quat_from_yaw};

/// The text formats this module reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrajectoryFormat {
    /// `t x y z qx qy qz qw`
    Tum,
    /// 12 numbers a line, 3×4 row-major, matched by index.
    Kitti,
    /// `t,delta_distance_m,delta_heading_rad`
    Increments,
}

/// One planar dead-reckoning step ending at stamp `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Increment {
    /// Stamp (s) of the pose reached after this step.
    pub t: f64,
    /// Distance driven along the heading before the step (m).
    pub delta_distance_m: f64,
    /// Heading change (rad, counter-clockwise).
    pub delta_heading_rad: f64,
}

/// The steps of an increments CSV, and the rows left out as repeats.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Increments {
    /// The steps, stamps strictly increasing.
    pub steps: Vec<Increment>,
    /// Line numbers (1-based) of rows that repeated the row before them exactly (same stamp,
    /// distance and heading change): a logger that wrote a row twice. Each was dropped, not
    /// integrated a second time.
    pub repeated_lines: Vec<usize>,
}

/// What [`parse_auto`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum Parsed {
    /// Poses (TUM or KITTI).
    Trajectory(Trajectory),
    /// Increments, to be integrated from a start pose.
    Increments(Increments),
}

/// Lines that carry data: (1-based line number, trimmed text). Skips blanks and `#` comments.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

fn tokens(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
}

fn is_numeric_line(line: &str) -> bool {
    tokens(line).all(|t| t.parse::<f64>().is_ok())
}

/// Parses the numbers of one line, requiring exactly `n` of them, all finite.
fn numbers<const N: usize>(line_no: usize, line: &str, what: &str) -> Result<[f64; N], EvalError> {
    let mut out = [0.0; N];
    let mut count = 0;
    for (col, tok) in tokens(line).enumerate() {
        if col < N {
            let v: f64 = tok.parse().map_err(|_| EvalError::Parse {
                line: line_no,
                what: format!("column {}: '{tok}' is not a number", col + 1),
            })?;
            if !v.is_finite() {
                return Err(EvalError::Parse {
                    line: line_no,
                    what: format!("column {}: '{tok}' is not finite", col + 1),
                });
            }
            out[col] = v;
        }
        count += 1;
    }
    if count != N {
        return Err(EvalError::Parse {
            line: line_no,
            what: format!("expected {N} numbers ({what}), found {count} in '{line}'"),
        });
    }
    Ok(out)
}

/// Detects the format from the first data line.
pub fn detect_format(text: &str) -> Result<TrajectoryFormat, EvalError> {
    let Some((line_no, line)) = data_lines(text).next() else {
        return Err(EvalError::Format(
            "no data lines (empty or only comments)".into(),
        ));
    };
    if !is_numeric_line(line) {
        let lower = line.to_ascii_lowercase();
        if lower.contains("delta_distance") {
            return Ok(TrajectoryFormat::Increments);
        }
        if tokens(line).count() == 8 {
            return Ok(TrajectoryFormat::Tum); // a CSV header such as t,x,y,z,qx,qy,qz,qw
        }
        return Err(EvalError::Format(format!(
            "line {line_no}: '{line}' is neither numbers nor a known header"
        )));
    }
    match tokens(line).count() {
        8 => Ok(TrajectoryFormat::Tum),
        12 => Ok(TrajectoryFormat::Kitti),
        3 => Ok(TrajectoryFormat::Increments),
        n => Err(EvalError::Format(format!(
            "line {line_no}: {n} numbers; expected 8 (TUM: t x y z qx qy qz qw), 12 (KITTI 3x4) \
             or 3 (increments t,delta_distance_m,delta_heading_rad)"
        ))),
    }
}

/// Parses any supported format (see [`detect_format`]).
pub fn parse_auto(text: &str) -> Result<Parsed, EvalError> {
    Ok(match detect_format(text)? {
        TrajectoryFormat::Tum => Parsed::Trajectory(parse_tum(text)?),
        TrajectoryFormat::Kitti => Parsed::Trajectory(parse_kitti(text)?),
        TrajectoryFormat::Increments => Parsed::Increments(parse_increments_csv(text)?),
    })
}

/// Skips one leading header line (non-numeric) if present.
fn skip_header<'a>(
    lines: impl Iterator<Item = (usize, &'a str)>,
) -> impl Iterator<Item = (usize, &'a str)> {
    let mut first = true;
    lines.filter(move |(_, l)| {
        let keep = !first || is_numeric_line(l);
        first = false;
        keep
    })
}

/// Parses a TUM trajectory (`t x y z qx qy qz qw`).
pub fn parse_tum(text: &str) -> Result<Trajectory, EvalError> {
    let mut stamps = Vec::new();
    let mut poses = Vec::new();
    for (line_no, line) in skip_header(data_lines(text)) {
        let [t, x, y, z, qx, qy, qz, qw] = numbers::<8>(line_no, line, "t x y z qx qy qz qw")?;
        let q =
            normalize_quat(&Quaternion::new(qw, qx, qy, qz)).ok_or_else(|| EvalError::Parse {
                line: line_no,
                what: format!("quaternion ({qx}, {qy}, {qz}, {qw}) has zero norm"),
            })?;
        if let Some(&prev) = stamps.last()
            && t < prev
        {
            return Err(EvalError::Parse {
                line: line_no,
                what: format!("stamp {t} is before the previous stamp {prev}"),
            });
        }
        stamps.push(t);
        poses.push(Isometry3::from_parts(Translation3::new(x, y, z), q));
    }
    if poses.is_empty() {
        return Err(EvalError::Format("no poses".into()));
    }
    Ok(Trajectory {
        stamps,
        poses,
        pose_covariance: None,
    })
}

/// Parses a KITTI pose file (12 numbers a line); stamp of pose k = k.
pub fn parse_kitti(text: &str) -> Result<Trajectory, EvalError> {
    let mut stamps = Vec::new();
    let mut poses = Vec::new();
    for (line_no, line) in data_lines(text) {
        let v = numbers::<12>(line_no, line, "3x4 row-major [R | t]")?;
        let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
        if (m.determinant() - 1.0).abs() > 1e-2 {
            return Err(EvalError::Parse {
                line: line_no,
                what: format!(
                    "the 3x3 block is not a rotation (determinant {})",
                    m.determinant()
                ),
            });
        }
        let r = nearest_rotation(&m);
        stamps.push(stamps.len() as f64);
        poses.push(Isometry3::from_parts(
            Translation3::new(v[3], v[7], v[11]),
            UnitQuaternion::from_rotation_matrix(&r),
        ));
    }
    if poses.is_empty() {
        return Err(EvalError::Format("no poses".into()));
    }
    Ok(Trajectory {
        stamps,
        poses,
        pose_covariance: None,
    })
}

/// The rotation nearest to `m` in the Frobenius norm: `U·diag(1, 1, det(UVᵀ))·Vᵀ`.
fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let mut fix = Matrix3::identity();
    fix[(2, 2)] = (u * v_t).determinant().signum();
    Rotation3::from_matrix_unchecked(u * fix * v_t)
}

/// Parses `t,delta_distance_m,delta_heading_rad` rows. A header line, if present, may order the
/// three columns in any way (matched by name: `t`/`time`/`stamp`, `*distance*`, `*heading*`).
///
/// Each step is held to physical bounds: a distance within ±1e7 m (the shared distance limit,
/// `reckon_core::limits`) and a heading change within one turn; anything beyond is an error
/// naming the line and the value (a step of 1e300 m would square to infinity in every
/// metric). A row that repeats the one before it exactly is dropped and its line recorded in
/// [`Increments::repeated_lines`]; a second, different row with the same stamp is an error
/// (two steps cannot end at one instant).
pub fn parse_increments_csv(text: &str) -> Result<Increments, EvalError> {
    let mut order = [0usize, 1, 2];
    let mut out: Vec<Increment> = Vec::new();
    let mut repeated = Vec::new();
    for (k, (line_no, line)) in data_lines(text).enumerate() {
        if k == 0 && !is_numeric_line(line) {
            let names: Vec<String> = tokens(line).map(|t| t.to_ascii_lowercase()).collect();
            let find = |pred: &dyn Fn(&str) -> bool, what: &str| {
                names
                    .iter()
                    .position(|n| pred(n))
                    .ok_or_else(|| EvalError::Parse {
                        line: line_no,
                        what: format!("header '{line}' has no {what} column"),
                    })
            };
            if names.len() != 3 {
                return Err(EvalError::Parse {
                    line: line_no,
                    what: format!("header '{line}' must name 3 columns"),
                });
            }
            order = [
                find(
                    &|n| n == "t" || n.contains("time") || n.contains("stamp"),
                    "time",
                )?,
                find(&|n| n.contains("distance"), "delta_distance_m")?,
                find(
                    &|n| n.contains("heading") || n.contains("yaw"),
                    "delta_heading_rad",
                )?,
            ];
            continue;
        }
        let v = numbers::<3>(line_no, line, "t,delta_distance_m,delta_heading_rad")?;
        let inc = Increment {
            t: v[order[0]],
            delta_distance_m: v[order[1]],
            delta_heading_rad: v[order[2]],
        };
        let held = limits::distance_m("delta_distance_m", inc.delta_distance_m)
            .and_then(|_| limits::angle_rad("delta_heading_rad", inc.delta_heading_rad));
        if let Err(e) = held {
            return Err(EvalError::Parse {
                line: line_no,
                what: e.to_string(),
            });
        }
        if let Some(prev) = out.last() {
            if inc == *prev {
                repeated.push(line_no);
                continue;
            }
            if inc.t <= prev.t {
                let why = if inc.t == prev.t {
                    "is the previous row's stamp with a different step (two steps cannot end \
                     at one instant)"
                } else {
                    "is before the previous stamp"
                };
                return Err(EvalError::Parse {
                    line: line_no,
                    what: format!("stamp {} {why} {}", inc.t, prev.t),
                });
            }
        }
        out.push(inc);
    }
    if out.is_empty() {
        return Err(EvalError::Format("no increments".into()));
    }
    Ok(Increments {
        steps: out,
        repeated_lines: repeated,
    })
}

/// Integrates planar increments from `world_from_start` at `start_stamp`:
/// pose 0 is the start; then for each increment `x += d·cos θ; y += d·sin θ; θ += dθ`.
/// z stays at the start's z; roll and pitch are zero (planar dead reckoning).
pub fn integrate_increments(
    start_stamp: f64,
    world_from_start: &Isometry3<f64>,
    increments: &[Increment],
) -> Trajectory {
    let p0 = world_from_start.translation.vector;
    let (mut x, mut y, z) = (p0.x, p0.y, p0.z);
    let mut heading = crate::trajectory::yaw_of(&world_from_start.rotation);
    let pose = |x: f64, y: f64, th: f64| {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::new_unchecked(quat_from_yaw(th)),
        )
    };
    let mut stamps = Vec::with_capacity(increments.len() + 1);
    let mut poses = Vec::with_capacity(increments.len() + 1);
    stamps.push(start_stamp);
    poses.push(pose(x, y, heading));
    for inc in increments {
        x += inc.delta_distance_m * heading.cos();
        y += inc.delta_distance_m * heading.sin();
        heading += inc.delta_heading_rad;
        stamps.push(inc.t);
        poses.push(pose(x, y, heading));
    }
    Trajectory {
        stamps,
        poses,
        pose_covariance: None,
    }
}

/// Writes a trajectory as TUM text (`%.9f` stamps, full-precision values).
pub fn to_tum(traj: &Trajectory) -> String {
    let mut s = String::with_capacity(traj.len() * 96);
    for (t, p) in traj.stamps.iter().zip(&traj.poses) {
        let v = p.translation.vector;
        let q = p.rotation.quaternion();
        s.push_str(&format!(
            "{t:.9} {} {} {} {} {} {} {}\n",
            v.x, v.y, v.z, q.i, q.j, q.k, q.w
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn tum_with_comments_and_normalisation() {
        let text = "# header\n\n1.5 1 2 3 0 0 0 2\n2.5,4,5,6,0,0,1,1\n";
        let t = parse_tum(text).unwrap();
        assert_eq!(t.stamps, vec![1.5, 2.5]);
        assert_eq!(t.position(1), nalgebra::Vector3::new(4.0, 5.0, 6.0));
        // (0,0,1,1)/√2 is a 90° turn about z.
        assert_relative_eq!(t.yaw(1), FRAC_PI_2, epsilon = 1e-15);
        assert_relative_eq!(t.yaw(0), 0.0);
    }

    #[test]
    fn tum_errors_name_line_and_value() {
        let e = parse_tum("1 0 0 0 0 0 0 1\n# c\n2 0 abc 0 0 0 0 1\n").unwrap_err();
        assert_eq!(
            e,
            EvalError::Parse {
                line: 3,
                what: "column 3: 'abc' is not a number".into()
            }
        );
        let e = parse_tum("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n").unwrap_err();
        assert!(matches!(e, EvalError::Parse { line: 2, .. }), "{e}");
        assert!(e.to_string().contains("expected 8 numbers"), "{e}");
        let e = parse_tum("1 0 0 0 0 0 0 0\n").unwrap_err();
        assert!(e.to_string().contains("zero norm"), "{e}");
        let e = parse_tum("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n").unwrap_err();
        assert!(matches!(e, EvalError::Parse { line: 2, .. }), "{e}");
        let e = parse_tum("1 0 0 nan 0 0 0 1\n").unwrap_err();
        assert!(e.to_string().contains("'nan' is not finite"), "{e}");
    }

    #[test]
    fn kitti_rows_and_index_stamps() {
        // Row-major [R|t] with R = Rz(90°): first row (0 -1 0 | 10), second (1 0 0 | 20).
        let text = "1 0 0 0 0 1 0 0 0 0 1 0\n0 -1 0 10 1 0 0 20 0 0 1 30\n";
        let t = parse_kitti(text).unwrap();
        assert_eq!(t.stamps, vec![0.0, 1.0]);
        assert_eq!(t.position(1), nalgebra::Vector3::new(10.0, 20.0, 30.0));
        assert_relative_eq!(t.yaw(1), FRAC_PI_2, epsilon = 1e-12);
        let e = parse_kitti("1 0 0 0 0 1 0 0 0 0 1\n").unwrap_err();
        assert!(matches!(e, EvalError::Parse { line: 1, .. }));
        let e = parse_kitti("2 0 0 0 0 1 0 0 0 0 1 0\n").unwrap_err();
        assert!(e.to_string().contains("determinant 2"), "{e}");
    }

    #[test]
    fn detects_formats() {
        assert_eq!(
            detect_format("# c\n1 0 0 0 0 0 0 1").unwrap(),
            TrajectoryFormat::Tum
        );
        assert_eq!(
            detect_format("1 0 0 0 0 1 0 0 0 0 1 0").unwrap(),
            TrajectoryFormat::Kitti
        );
        assert_eq!(
            detect_format("t,delta_distance_m,delta_heading_rad\n1,0,0").unwrap(),
            TrajectoryFormat::Increments
        );
        assert!(matches!(
            detect_format("1 2 3 4"),
            Err(EvalError::Format(_))
        ));
        assert!(matches!(
            detect_format("# only\n"),
            Err(EvalError::Format(_))
        ));
    }

    #[test]
    fn increments_integrate_translate_then_turn() {
        let incs = parse_increments_csv(
            "t,delta_distance_m,delta_heading_rad\n1,1,1.5707963267948966\n2,2,0\n",
        )
        .unwrap()
        .steps;
        assert_eq!(incs.len(), 2);
        let start =
            Isometry3::from_parts(Translation3::new(5.0, 1.0, 0.0), UnitQuaternion::identity());
        let t = integrate_increments(0.0, &start, &incs);
        assert_eq!(t.stamps, vec![0.0, 1.0, 2.0]);
        // Step 1 drives 1 m along +x (old heading 0) and then turns left 90°.
        assert_relative_eq!(t.position(1).x, 6.0, epsilon = 1e-15);
        assert_relative_eq!(t.position(1).y, 1.0, epsilon = 1e-15);
        assert_relative_eq!(t.yaw(1), FRAC_PI_2, epsilon = 1e-15);
        // Step 2 drives 2 m along +y.
        assert_relative_eq!(t.position(2).x, 6.0, epsilon = 1e-15);
        assert_relative_eq!(t.position(2).y, 3.0, epsilon = 1e-15);
    }

    #[test]
    fn increments_header_order_and_errors() {
        let incs = parse_increments_csv("delta_heading_rad,t,delta_distance_m\n0.5,3,2\n")
            .unwrap()
            .steps;
        assert_eq!(
            incs[0],
            Increment {
                t: 3.0,
                delta_distance_m: 2.0,
                delta_heading_rad: 0.5
            }
        );
        let e = parse_increments_csv("t,delta_distance_m,delta_heading_rad\n1,x,0\n").unwrap_err();
        assert_eq!(
            e,
            EvalError::Parse {
                line: 2,
                what: "column 2: 'x' is not a number".into()
            }
        );
    }

    #[test]
    fn issue34_an_impossible_step_is_refused_with_its_line() {
        // S10: one step of 1e300 m printed `rmse inf`.
        let e = parse_increments_csv("t,delta_distance_m,delta_heading_rad\n1,1,0\n2,1e300,0\n")
            .unwrap_err();
        assert!(matches!(e, EvalError::Parse { line: 3, .. }), "{e}");
        assert!(e.to_string().contains("delta_distance_m = 1e300"), "{e}");
        let e = parse_increments_csv("1,1,0\n2,1,1e300\n").unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("delta_heading_rad"),
            "{e}"
        );
        // the limits themselves are steps
        let ok = parse_increments_csv("1,1e7,0\n2,-1e7,-6.283185307179586\n").unwrap();
        assert_eq!(ok.steps.len(), 2);
    }

    #[test]
    fn issue34_a_repeated_row_is_integrated_once_and_counted() {
        // S10: a row written twice drove its metre twice.
        let text = "t,delta_distance_m,delta_heading_rad\n1,1,0\n1,1,0\n2,1,0\n2,1,0\n2,1,0\n";
        let incs = parse_increments_csv(text).unwrap();
        assert_eq!(incs.repeated_lines, vec![3, 5, 6]);
        let t = integrate_increments(0.0, &Isometry3::identity(), &incs.steps);
        assert_eq!(t.stamps, vec![0.0, 1.0, 2.0]);
        assert_eq!(t.position(2).x, 2.0); // 1 m + 1 m, not 5 m
        // the same stamp with a different step is not a repeat: refused with its line
        let e = parse_increments_csv("1,1,0\n1,2,0\n").unwrap_err();
        assert!(matches!(e, EvalError::Parse { line: 2, .. }), "{e}");
        assert!(
            e.to_string()
                .contains("two steps cannot end at one instant"),
            "{e}"
        );
    }
}

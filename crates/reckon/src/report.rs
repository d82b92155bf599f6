//! Builds the study report (drift table, plots, parameters) from a [`StudyResult`].
//!
//! Plots per filter: trajectory overlay (truth vs each sensor set) and horizontal position
//! error vs time (log scale). Per sensor set × filter: the error with the filter's own 3σ
//! band (3·√(σx² + σy²)), forward speed and heading against the truth, and the position NEES
//! (2 dof) with its per-sample 95 % χ² band. All from the first seed's recording.

use crate::fusion::{FilterName, time_key};
use crate::study::{StudyResult, fmt_m};
use reckon_core::rotation::wrap_angle;
use reckon_eval::associate::{AssociationOptions, associate};
use reckon_eval::{Trajectory, chi2_interval};
use reckon_report::{Band, Block, Plot, Report, Section, Series, Table};

/// Thesis table 4.1 (Gazebo + robot_localization, one drive): drift at 5, 30, 60 s in metres.
pub const THESIS_TABLE: [(&str, [f64; 3]); 4] = [
    ("wheel", [0.13, 4.8, 7.657]),
    ("wheel+gyro", [0.31, 0.35, 0.14]),
    ("wheel+imu", [0.29, 0.36, 0.14]),
    ("imu", [0.09, 13.7, 89.1]),
];

/// Per-pair series of one estimate against the truth.
struct Comparison {
    t: Vec<f64>,
    error: Vec<f64>,
    sigma3: Vec<f64>,
    heading_err_deg: Vec<f64>,
    nees: Vec<f64>,
    speed_est: Vec<(f64, f64)>,
}

fn compare(est: &Trajectory, speed: &[f64], truth: &Trajectory, t0: f64) -> Comparison {
    let a = associate(&est.stamps, &truth.stamps, &AssociationOptions::default());
    let mut c = Comparison {
        t: Vec::new(),
        error: Vec::new(),
        sigma3: Vec::new(),
        heading_err_deg: Vec::new(),
        nees: Vec::new(),
        speed_est: Vec::new(),
    };
    for (&i, &j) in a.est.iter().zip(&a.truth) {
        let d = est.position(i) - truth.position(j);
        let t = truth.stamps[j] - t0;
        c.t.push(t);
        c.error.push(d.x.hypot(d.y));
        c.heading_err_deg
            .push(wrap_angle(est.yaw(i) - truth.yaw(j)).to_degrees());
        c.speed_est.push((t, speed[i]));
        if let Some(cov) = &est.pose_covariance {
            let p = cov[i].xy();
            c.sigma3.push(3.0 * (p[(0, 0)] + p[(1, 1)]).max(0.0).sqrt());
            let e = nalgebra::Vector2::new(d.x, d.y);
            c.nees.push(
                p.try_inverse()
                    .map(|pi| (e.transpose() * pi * e)[(0, 0)])
                    .unwrap_or(f64::NAN),
            );
        }
    }
    c
}

fn drift_table(result: &StudyResult) -> Table {
    let spec = &result.spec;
    let mut header = vec!["sensors".to_string(), "filter".to_string()];
    for t in &spec.drift_times_s {
        header.push(format!("drift {} s: mean (p95) m", time_key(*t)));
    }
    header.push("ANEES (2 dof)".into());
    let rows = result
        .rows
        .iter()
        .map(|r| {
            let mut row = vec![r.sensors.clone(), r.filter.to_string()];
            for d in &r.drift {
                row.push(match d {
                    Some(s) => format!("{} ({})", fmt_m(s.mean), fmt_m(s.p95)),
                    None => "–".into(),
                });
            }
            row.push(r.anees.map(|a| format!("{a:.2}")).unwrap_or("–".into()));
            row
        })
        .collect();
    Table {
        caption: format!(
            "Drift after the start of dead reckoning, {} seeds of '{}'",
            spec.seeds, spec.scenario.name
        ),
        header,
        rows,
    }
}

fn thesis_table(result: &StudyResult) -> Option<Table> {
    let spec = &result.spec;
    let idx: Vec<usize> = [5.0, 30.0, 60.0]
        .iter()
        .map(|t| spec.drift_times_s.iter().position(|x| x == t))
        .collect::<Option<_>>()?;
    let filter = *spec.filters.first()?;
    let mut rows = Vec::new();
    for (name, thesis) in THESIS_TABLE {
        let Some(r) = result
            .rows
            .iter()
            .find(|r| r.sensors == name && r.filter == filter)
        else {
            continue;
        };
        let mut row = vec![name.to_string()];
        for (k, &i) in idx.iter().enumerate() {
            row.push(format!("{}", thesis[k]));
            row.push(r.drift[i].map(|s| fmt_m(s.mean)).unwrap_or("–".into()));
        }
        rows.push(row);
    }
    (!rows.is_empty()).then(|| Table {
        caption: format!("Thesis table 4.1 (one Gazebo drive) beside reckon's {filter} mean"),
        header: vec![
            "sensors".into(),
            "thesis 5 s".into(),
            "reckon 5 s".into(),
            "thesis 30 s".into(),
            "reckon 30 s".into(),
            "thesis 60 s".into(),
            "reckon 60 s".into(),
        ],
        rows,
    })
}

fn truth_view(truth: &Trajectory) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in truth.positions() {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    let m = 0.35 * (x1 - x0).max(y1 - y0).max(1.0);
    (x0 - m, x1 + m, y0 - m, y1 + m)
}

fn xy(t: &Trajectory) -> Vec<(f64, f64)> {
    t.positions().iter().map(|p| (p.x, p.y)).collect()
}

fn filter_plots(result: &StudyResult, filter: FilterName) -> Vec<Block> {
    let Some(show) = &result.showcase else {
        return Vec::new();
    };
    let t0 = show.truth.stamps[0];
    let mut traj = Plot {
        title: format!("Trajectories, {filter} (seed 0)"),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        equal_aspect: true,
        view: Some(truth_view(&show.truth)),
        ..Default::default()
    };
    traj.series.push(Series {
        label: "truth".into(),
        points: xy(&show.truth),
        color: Some("#000".into()),
        dashed: true,
    });
    let mut err = Plot {
        title: format!("Position error, {filter} (seed 0)"),
        x_label: "time since start [s]".into(),
        y_label: "horizontal error [m]".into(),
        log_y: true,
        ..Default::default()
    };
    for (sensors, f, est, speed) in &show.runs {
        if *f != filter {
            continue;
        }
        // One colour per sensor set, the same in every filter's plots.
        let i = result
            .spec
            .sensors
            .iter()
            .position(|s| s == sensors)
            .unwrap_or(0);
        let color = reckon_report::svg::PALETTE[1 + i % 7].to_string();
        traj.series.push(Series {
            label: sensors.clone(),
            points: xy(est),
            color: Some(color.clone()),
            dashed: false,
        });
        let c = compare(est, speed, &show.truth, t0);
        err.series.push(Series {
            label: sensors.clone(),
            points: c.t.iter().copied().zip(c.error.iter().copied()).collect(),
            color: Some(color),
            dashed: false,
        });
    }
    vec![Block::Plot(traj), Block::Plot(err)]
}

fn detail_section(result: &StudyResult, idx: usize) -> Option<Section> {
    let show = result.showcase.as_ref()?;
    let (sensors, filter, est, speed) = show.runs.get(idx)?;
    let t0 = show.truth.stamps[0];
    let c = compare(est, speed, &show.truth, t0);
    let mut blocks = Vec::new();
    let mut err = Plot {
        title: "Position error and the filter's 3σ".into(),
        x_label: "time since start [s]".into(),
        y_label: "horizontal error [m]".into(),
        ..Default::default()
    };
    if !c.sigma3.is_empty() {
        err.bands.push(Band {
            label: "±3σ (filter)".into(),
            x: c.t.clone(),
            lower: vec![0.0; c.t.len()],
            upper: c.sigma3.clone(),
            color: Some("#0072B2".into()),
        });
    }
    err.series.push(Series {
        label: "error".into(),
        points: c.t.iter().copied().zip(c.error.iter().copied()).collect(),
        color: Some("#D55E00".into()),
        dashed: false,
    });
    blocks.push(Block::Plot(err));
    let truth_speed: Vec<(f64, f64)> = show
        .truth
        .stamps
        .iter()
        .map(|t| t - t0)
        .zip(show.truth_speed.iter().copied())
        .collect();
    blocks.push(Block::Plot(Plot {
        title: "Forward speed".into(),
        x_label: "time since start [s]".into(),
        y_label: "vx [m/s]".into(),
        series: vec![
            Series {
                label: "truth".into(),
                points: truth_speed,
                color: Some("#000".into()),
                dashed: true,
            },
            Series {
                label: "estimate".into(),
                points: c.speed_est.clone(),
                color: Some("#009E73".into()),
                dashed: false,
            },
        ],
        ..Default::default()
    }));
    blocks.push(Block::Plot(Plot {
        title: "Heading error".into(),
        x_label: "time since start [s]".into(),
        y_label: "ψ_est − ψ_truth [deg]".into(),
        series: vec![Series {
            label: "heading error".into(),
            points: c
                .t
                .iter()
                .copied()
                .zip(c.heading_err_deg.iter().copied())
                .collect(),
            color: Some("#CC79A7".into()),
            dashed: false,
        }],
        ..Default::default()
    }));
    if !c.nees.is_empty() {
        let (lo, hi) = chi2_interval(0.95, 2.0);
        blocks.push(Block::Plot(Plot {
            title: "Position NEES (2 dof)".into(),
            x_label: "time since start [s]".into(),
            y_label: "NEES".into(),
            log_y: true,
            hlines: vec![
                (lo, format!("χ² 2.5 % {lo:.3}")),
                (hi, format!("χ² 97.5 % {hi:.2}")),
            ],
            series: vec![Series {
                label: "NEES".into(),
                points: c.t.iter().copied().zip(c.nees.iter().copied()).collect(),
                color: Some("#0072B2".into()),
                dashed: false,
            }],
            ..Default::default()
        }));
    }
    Some(Section {
        heading: format!("{sensors} · {filter}"),
        blocks,
    })
}

/// The full report of a study.
pub fn build(result: &StudyResult, title: &str) -> Report {
    let spec = &result.spec;
    let mut sections = Vec::new();
    let mut summary = vec![
        Block::Paragraph(format!(
            "Scenario '{}': {}. {} seeds (base seed {}), filters {}, sensor sets {}.",
            spec.scenario.name,
            spec.scenario.description,
            spec.seeds,
            spec.base_seed,
            spec.filters
                .iter()
                .map(|f| f.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            spec.sensors.join(", "),
        )),
        Block::Table(drift_table(result)),
    ];
    if let Some(t) = thesis_table(result) {
        summary.push(Block::Table(t));
    }
    summary.push(Block::Paragraph(
        "Drift is the horizontal position error t seconds after dead reckoning starts (the recording start; for +gnss sets the first GNSS outage start). ANEES is the time- and seed-averaged 2-dof position NEES: about 2 means the filter's covariance is honest, far above 2 over-confident.".into(),
    ));
    sections.push(Section {
        heading: "Drift".into(),
        blocks: summary,
    });
    for &f in &spec.filters {
        sections.push(Section {
            heading: format!("Trajectories and error, {f}"),
            blocks: filter_plots(result, f),
        });
    }
    if let Some(show) = &result.showcase {
        for i in 0..show.runs.len() {
            if let Some(s) = detail_section(result, i) {
                sections.push(s);
            }
        }
    }
    sections.push(Section {
        heading: "Scenario and sensor parameters".into(),
        blocks: vec![Block::Code(format!("{:#?}", spec.scenario))],
    });
    Report {
        title: title.to_string(),
        subtitle: format!(
            "reckon {} — dead-reckoning drift study",
            env!("CARGO_PKG_VERSION")
        ),
        sections,
    }
}

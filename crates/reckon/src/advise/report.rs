//! The `--report` HTML of an advise run: the answer sentence, the choice, the cost/accuracy
//! frontier (plot and table), the longest outage per sensor set and the price table.

use super::answer::{Answer, describe_hardware, score};
use super::racing::Outcome;
use super::shard::Part;
use crate::study::fmt_m;
use reckon_report::{Block, Plot, Report, Section, Series, Table};

fn cell(v: Option<f64>) -> String {
    v.map_or("–".into(), fmt_m)
}

fn config_table(answer: &Answer, caption: &str, rows: &[&Outcome]) -> Table {
    let mut header: Vec<String> = ["sensors", "hardware", "filter", "cost"]
        .map(String::from)
        .to_vec();
    for r in &answer.requirements {
        header.push(format!("{} ({})", r, r.metric.unit()));
        header.push("95 % CI".into());
    }
    header.push("seeds".into());
    header.push("meets".into());
    let rows = rows
        .iter()
        .map(|o| {
            let mut row = vec![
                o.config.sensors.clone(),
                describe_hardware(o),
                o.config.filter.clone(),
                format!("{:.0}", o.config.cost),
            ];
            for r in &answer.requirements {
                let m = answer
                    .metrics
                    .iter()
                    .position(|m| *m == r.metric)
                    .unwrap_or(0);
                row.push(cell(o.metrics[m].get(r.statistic)));
                row.push(
                    o.metrics[m]
                        .ci(r.statistic)
                        .map_or("–".into(), |[a, b]| format!("{}–{}", fmt_m(a), fmt_m(b))),
                );
            }
            row.push(format!(
                "{}{}",
                o.seeds,
                if o.stopped_early { " (stopped)" } else { "" }
            ));
            row.push(
                if super::answer::meets(&answer.requirements, &answer.metrics, answer.seeds, o) {
                    "yes"
                } else {
                    "no"
                }
                .into(),
            );
            row
        })
        .collect();
    Table {
        caption: caption.into(),
        header,
        rows,
    }
}

fn frontier_plot(answer: &Answer, part: &Part) -> Plot {
    let os = &part.outcomes;
    let req = &answer.requirements[0];
    let m = answer
        .metrics
        .iter()
        .position(|m| *m == req.metric)
        .unwrap_or(0);
    let y = |o: &Outcome| o.metrics[m].get(req.statistic);
    // x: cost; a free configuration is drawn at 1 on the log axis
    let x = |o: &Outcome| o.config.cost.max(1.0);
    let all: Vec<(f64, f64)> = os.iter().filter_map(|o| y(o).map(|v| (x(o), v))).collect();
    let frontier: Vec<(f64, f64)> = answer
        .frontier
        .iter()
        .filter_map(|&i| y(&os[i]).map(|v| (x(&os[i]), v)))
        .collect();
    let mut markers = vec![
        Series {
            label: "configurations".into(),
            points: all,
            color: Some("#bbbbbb".into()),
            dashed: false,
        },
        Series {
            label: "frontier".into(),
            points: frontier.clone(),
            color: Some("#0072B2".into()),
            dashed: false,
        },
    ];
    if let Some(c) = answer.choice
        && let Some(v) = y(&os[c])
    {
        markers.push(Series {
            label: "choice".into(),
            points: vec![(x(&os[c]), v)],
            color: Some("#D55E00".into()),
            dashed: false,
        });
    }
    Plot {
        title: "Cost against accuracy".into(),
        x_label: format!("cost [{}]", answer.currency),
        y_label: format!("{} [{}]", req.metric_label(), req.metric.unit()),
        series: vec![Series {
            label: "Pareto frontier".into(),
            points: frontier,
            color: Some("#0072B2".into()),
            dashed: false,
        }],
        markers,
        hlines: vec![(req.bound, "requirement".into())],
        log_x: true,
        log_y: true,
        ..Default::default()
    }
}

/// Builds the report document.
pub fn build(answer: &Answer, part: &Part, costs_text: &str) -> Report {
    let os = &part.outcomes;
    let mut sections = vec![Section {
        heading: "Answer".into(),
        blocks: vec![Block::Paragraph(answer.sentence.clone())],
    }];
    if let Some(c) = answer.choice {
        sections.push(Section {
            heading: "Choice".into(),
            blocks: vec![Block::Table(config_table(answer, "", &[&os[c]]))],
        });
    }
    let frontier: Vec<&Outcome> = answer.frontier.iter().map(|&i| &os[i]).collect();
    sections.push(Section {
        heading: "Cost/accuracy frontier".into(),
        blocks: vec![
            Block::Plot(frontier_plot(answer, part)),
            Block::Paragraph(format!(
                "Each dot is one of the {} configurations searched (score = worst statistic/bound over the requirements; stopped configurations are drawn with the seeds they ran). The frontier holds those that no other configuration beats on both cost and score.",
                os.len()
            )),
            Block::Table(config_table(answer, "Pareto frontier, by cost", &frontier)),
        ],
    });
    if !answer.max_outage_s.is_empty() {
        sections.push(Section {
            heading: "Longest GNSS outage per sensor set".into(),
            blocks: vec![
                Block::Paragraph("For each sensor set, the longest time after the last position fix (1 s steps) for which its best configuration still keeps every drift requirement's statistic within its bound: the interval at which absolute fixes are needed.".into()),
                Block::Table(Table {
                    caption: String::new(),
                    header: vec!["sensors".into(), "longest outage [s]".into()],
                    rows: answer
                        .max_outage_s
                        .iter()
                        .map(|(k, v)| vec![k.clone(), format!("{v:.0}")])
                        .collect(),
                }),
            ],
        });
    }
    let best_score = answer
        .frontier
        .last()
        .map(|&i| score(&answer.requirements, &answer.metrics, &os[i]));
    sections.push(Section {
        heading: "Effort and prices".into(),
        blocks: vec![
            Block::Paragraph(format!(
                "{} filter runs of {} without early stopping; {} simulations (one per seed and hardware) instead of {}. Best score on the frontier: {}.",
                part.effort.filter_runs,
                part.run.configurations * part.run.seeds,
                part.effort.simulations,
                part.run.configurations * part.run.seeds,
                best_score.map_or("–".into(), |s| format!("{s:.3}"))
            )),
            Block::Code(costs_text.to_string()),
        ],
    });
    Report {
        title: format!("reckon advise: {}", part.run.scenario),
        subtitle: format!(
            "{} seeds from base seed {}; requirements: {}",
            part.run.seeds,
            part.run.base_seed,
            part.run.requirements.join("; ")
        ),
        sections,
    }
}

//! The report document: one self-contained HTML file (inline CSS and SVG, no scripts, no
//! network), built from sections of headings, paragraphs, tables and plots.

use crate::svg::{Plot, escape, render_svg_with_id};
use std::fmt::Write;

/// A table with a header row; cells are plain text (escaped on output).
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// One piece of a section.
#[derive(Debug, Clone)]
pub enum Block {
    Paragraph(String),
    Table(Table),
    Plot(Plot),
    /// Pre-formatted text (configuration dumps).
    Code(String),
}

/// A titled section.
#[derive(Debug, Clone, Default)]
pub struct Section {
    pub heading: String,
    pub blocks: Vec<Block>,
}

/// The whole report.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub title: String,
    pub subtitle: String,
    pub sections: Vec<Section>,
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1340px;margin:24px auto;padding:0 16px;color:#222}\
h1{margin-bottom:4px}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:36px}\
table{border-collapse:collapse;margin:12px 0}td,th{border:1px solid #bbb;padding:4px 10px;text-align:right}\
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}caption{caption-side:top;text-align:left;font-weight:bold;padding:4px 0}\
.plots{display:flex;flex-wrap:wrap;gap:8px}pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}\
.sub{color:#555;margin-top:0}";

fn render_table(out: &mut String, t: &Table) {
    out.push_str("<table>");
    if !t.caption.is_empty() {
        let _ = write!(out, "<caption>{}</caption>", escape(&t.caption));
    }
    out.push_str("<thead><tr>");
    for h in &t.header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead><tbody>");
    for row in &t.rows {
        out.push_str("<tr>");
        for c in row {
            let _ = write!(out, "<td>{}</td>", escape(c));
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>\n");
}

/// Renders the report as one HTML document.
pub fn render_html(report: &Report) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>\n<h1>{}</h1>\n<p class=\"sub\">{}</p>\n",
        escape(&report.title),
        escape(&report.title),
        escape(&report.subtitle)
    );
    let mut plot_no = 0usize;
    for section in &report.sections {
        let _ = writeln!(out, "<h2>{}</h2>", escape(&section.heading));
        let mut in_plots = false;
        for block in &section.blocks {
            let is_plot = matches!(block, Block::Plot(_));
            if is_plot && !in_plots {
                out.push_str("<div class=\"plots\">\n");
                in_plots = true;
            } else if !is_plot && in_plots {
                out.push_str("</div>\n");
                in_plots = false;
            }
            match block {
                Block::Paragraph(p) => {
                    let _ = writeln!(out, "<p>{}</p>", escape(p));
                }
                Block::Table(t) => render_table(&mut out, t),
                Block::Plot(p) => {
                    plot_no += 1;
                    out.push_str(&render_svg_with_id(p, &format!("p{plot_no}")));
                }
                Block::Code(c) => {
                    let _ = writeln!(out, "<pre>{}</pre>", escape(c));
                }
            }
        }
        if in_plots {
            out.push_str("</div>\n");
        }
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg::Series;

    #[test]
    fn is_self_contained_and_escaped() {
        let r = Report {
            title: "T & co".into(),
            subtitle: String::new(),
            sections: vec![Section {
                heading: "drift".into(),
                blocks: vec![
                    Block::Table(Table {
                        caption: "c".into(),
                        header: vec!["a".into(), "b".into()],
                        rows: vec![vec!["<x>".into(), "1.0".into()]],
                    }),
                    Block::Plot(Plot {
                        title: "p".into(),
                        series: vec![Series {
                            points: vec![(0.0, 0.0), (1.0, 1.0)],
                            ..Default::default()
                        }],
                        ..Default::default()
                    }),
                ],
            }],
        };
        let html = render_html(&r);
        assert!(html.contains("T &amp; co"));
        assert!(html.contains("<td>&lt;x&gt;</td>"));
        assert_eq!(html.matches("<svg").count(), 1);
        assert!(!html.contains("<script"));
        assert!(!html.contains("http://") || html.matches("http://").count() == 1);
    }
}

//! reckon-report: self-contained HTML reports with inline SVG plots.
//!
//! - [`svg`]: line plots (axes with "nice" ticks, legends, shaded bands, equal-aspect
//!   trajectory views) rendered to an SVG string.
//! - [`html`]: the report document: sections of headings, paragraphs, tables and plots,
//!   one file with no scripts and no network access.
//!
//! Everything returns `String`s; writing files is the caller's job.

pub mod html;
pub mod svg;

pub use html::{Block, Report, Section, Table};
pub use svg::{Band, Plot, Series};

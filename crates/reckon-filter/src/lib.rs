//! reckon-filter (being built)

pub mod eskf;

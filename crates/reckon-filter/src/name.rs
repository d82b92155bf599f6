//! The filters reckon runs, by name — the one vocabulary of `--filter`, `--filters`, study
//! tables, `advise` spaces and [`crate::FilterSpec::preset`] — and the estimation core each
//! runs.

use crate::FilterKind;

/// A filter reckon can run (`ekf`, `ukf`, `eskf`, `plain`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FilterName {
    /// robot_localization's EKF.
    Ekf,
    /// robot_localization's UKF.
    Ukf,
    /// The error-state filter with online calibration.
    Eskf,
    /// Plain integration: speed × heading from the gyro, the baseline.
    Plain,
}

/// The estimation core a filter runs: what `bench` times, what `tune` fits and which
/// configuration file describes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Core {
    /// A robot_localization kernel (EKF or UKF), configured by rl YAML.
    Rl(FilterKind),
    /// The error-state filter, configured by an ESKF TOML.
    Eskf,
    /// Plain integration: no noise model, no configuration file.
    Integration,
}

/// A filter name that is none of [`FilterName::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown filter '{0}' (known: ekf, ukf, eskf, plain)")]
pub struct UnknownFilter(pub String);

impl FilterName {
    /// The fusion filters, in table order: what `study`, `demo` and `advise` run when no
    /// filter is named (plain integration is asked for by name: it is the baseline, and runs
    /// on wheel+gyro sets only).
    pub const FUSION: [FilterName; 3] = [FilterName::Ekf, FilterName::Ukf, FilterName::Eskf];

    /// Every filter that exists, in table order.
    pub const ALL: [FilterName; 4] = [
        FilterName::Ekf,
        FilterName::Ukf,
        FilterName::Eskf,
        FilterName::Plain,
    ];

    /// The name as the command line and the tables write it.
    pub fn as_str(self) -> &'static str {
        match self {
            FilterName::Ekf => "ekf",
            FilterName::Ukf => "ukf",
            FilterName::Eskf => "eskf",
            FilterName::Plain => "plain",
        }
    }

    /// Parses a name (surrounding spaces ignored).
    pub fn parse(s: &str) -> Result<FilterName, UnknownFilter> {
        let s = s.trim();
        Self::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| UnknownFilter(s.to_string()))
    }

    /// The core this filter runs.
    pub fn core(self) -> Core {
        match self {
            FilterName::Ekf => Core::Rl(FilterKind::Ekf),
            FilterName::Ukf => Core::Rl(FilterKind::Ukf),
            FilterName::Eskf => Core::Eskf,
            FilterName::Plain => Core::Integration,
        }
    }
}

impl std::fmt::Display for FilterName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for FilterName {
    type Err = UnknownFilter;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FilterName::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_round_trips_and_unknown_names_list_the_choices() {
        for f in FilterName::ALL {
            assert_eq!(f.to_string().parse::<FilterName>(), Ok(f));
        }
        assert_eq!(FilterName::parse(" eskf "), Ok(FilterName::Eskf));
        let e = FilterName::parse("kalman").unwrap_err().to_string();
        assert_eq!(e, "unknown filter 'kalman' (known: ekf, ukf, eskf, plain)");
    }
}

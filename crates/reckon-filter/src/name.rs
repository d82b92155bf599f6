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

/// The format of a filter's configuration file: what `tune` writes and `--config` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigFormat {
    /// robot_localization YAML (`.yaml`, `.yml`): the EKF and the UKF.
    RlYaml,
    /// An ESKF TOML (`.toml`).
    EskfToml,
}

/// A filter with no parameters to tune (plain integration).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--filter {0}: plain integration has no noise parameters to tune")]
pub struct NotTunable(pub FilterName);

/// A tuned file's name whose extension is not its filter's configuration format; the
/// message says which format that is (the caller names the flag and the path).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WrongExtension {
    /// An ESKF configuration asked for in another format.
    #[error("the ESKF's configuration is TOML (.toml)")]
    EskfToml,
    /// An rl filter's configuration asked for in another format.
    #[error("the {0}'s configuration is robot_localization YAML (.yaml)")]
    RlYaml(FilterName),
}

impl ConfigFormat {
    /// The file extensions of the format, lower case, the preferred one first.
    pub fn extensions(self) -> &'static [&'static str] {
        match self {
            ConfigFormat::RlYaml => &["yaml", "yml"],
            ConfigFormat::EskfToml => &["toml"],
        }
    }

    /// Whether `path`'s extension (any case) is one of the format's.
    pub fn matches(self, path: &std::path::Path) -> bool {
        path.extension()
            .is_some_and(|e| self.extensions().iter().any(|x| e.eq_ignore_ascii_case(x)))
    }

    /// Checks that `path`, a configuration file of `filter` in this format, has one of its
    /// extensions: the error says which format it is.
    pub fn check_extension(
        self,
        filter: FilterName,
        path: &std::path::Path,
    ) -> Result<(), WrongExtension> {
        if self.matches(path) {
            return Ok(());
        }
        Err(match self {
            ConfigFormat::EskfToml => WrongExtension::EskfToml,
            ConfigFormat::RlYaml => WrongExtension::RlYaml(filter),
        })
    }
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

    /// The format of the configuration file a tune of this filter writes; plain integration
    /// has no parameters to tune.
    pub fn tuned_format(self) -> Result<ConfigFormat, NotTunable> {
        match self.core() {
            Core::Rl(_) => Ok(ConfigFormat::RlYaml),
            Core::Eskf => Ok(ConfigFormat::EskfToml),
            Core::Integration => Err(NotTunable(self)),
        }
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

    #[test]
    fn issue31_tuned_file_format_per_filter_and_plain_refused() {
        use std::path::Path;
        let check = |f: FilterName, p: &str| {
            let format = f.tuned_format().map_err(|e| e.to_string())?;
            format
                .check_extension(f, Path::new(p))
                .map(|()| format)
                .map_err(|e| e.to_string())
        };
        assert_eq!(check(FilterName::Ekf, "t.YAML"), Ok(ConfigFormat::RlYaml));
        assert_eq!(
            check(FilterName::Ukf, "dir.v2/t.yml"),
            Ok(ConfigFormat::RlYaml)
        );
        assert_eq!(
            check(FilterName::Eskf, "t.toml"),
            Ok(ConfigFormat::EskfToml)
        );
        let msg = |f, p| check(f, p).unwrap_err();
        assert_eq!(
            msg(FilterName::Ukf, "t.toml"),
            "the ukf's configuration is robot_localization YAML (.yaml)"
        );
        assert_eq!(
            msg(FilterName::Ekf, "yaml"),
            "the ekf's configuration is robot_localization YAML (.yaml)"
        );
        assert_eq!(
            msg(FilterName::Eskf, "t.yaml"),
            "the ESKF's configuration is TOML (.toml)"
        );
        for p in ["p.yaml", "p.toml", "p"] {
            assert_eq!(
                msg(FilterName::Plain, p),
                "--filter plain: plain integration has no noise parameters to tune"
            );
        }
    }
}

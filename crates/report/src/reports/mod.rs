//! Every report an experiment can ask for, one module each behind the
//! [`Report`](crate::report::Report) trait, and the registry that names them.
//!
//! Adding a report: a module here with a unit struct that implements [`Report`], and one
//! line in [`REGISTRY`]. Experiment files, the manifest and `orchestrator report` find it by
//! its name.

use std::fmt;

use crate::report::Report;

pub mod fig3;
pub mod fig4;
pub mod fig5;
pub mod heatmap;
pub mod scaling;
pub mod summary;
pub mod table5;
pub mod wta;

/// Every report, one line each.
pub const REGISTRY: &[&dyn Report] = &[
    &table5::Table5,
    &fig3::Fig3,
    &fig4::Fig4,
    &fig5::Fig5,
    &heatmap::Heatmap,
    &summary::SummaryTable,
    &scaling::Scaling,
    &wta::Wta,
];

/// A report of the registry, as experiment files and manifests name it.
#[derive(Clone, Copy)]
pub struct ReportKind(&'static dyn Report);

impl ReportKind {
    pub fn parse(name: &str) -> Option<ReportKind> {
        REGISTRY
            .iter()
            .find(|r| r.name() == name)
            .map(|r| ReportKind(*r))
    }

    /// The names of every report, in registry order.
    pub fn names() -> Vec<&'static str> {
        REGISTRY.iter().map(|r| r.name()).collect()
    }

    pub fn name(self) -> &'static str {
        self.0.name()
    }

    pub fn report(self) -> &'static dyn Report {
        self.0
    }
}

impl PartialEq for ReportKind {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl Eq for ReportKind {}

impl fmt::Debug for ReportKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for ReportKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for ReportKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        ReportKind::parse(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown report `{name}` (known: {})",
                ReportKind::names().join(", ")
            ))
        })
    }
}

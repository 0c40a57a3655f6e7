//! The `[scenario]` section: the scenario's name, description and base scenario.

use serde::{Deserialize, Serialize};

/// Scenario name and description.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioMeta {
    /// Short name, used in titles.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// The scenario this one starts from (a built-in name or a path relative to this file):
    /// its keys are read first and this file's keys override them, table by table; an array
    /// (e.g. `tracing.regions`) replaces the base's array whole. Empty: none.
    pub base: String,
}

impl Default for ScenarioMeta {
    fn default() -> Self {
        Self {
            name: "unnamed".into(),
            description: String::new(),
            base: String::new(),
        }
    }
}

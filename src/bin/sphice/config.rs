//! `sphice config`: print a scenario's resolved configuration.

use anyhow::Result;
use clap::Args;
use sphice::scenario;

#[derive(Args)]
pub struct ConfigArgs {
    /// Scenario file or built-in name.
    scenario: String,
    /// Override a configuration key by its dotted path.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ConfigArgs {
    /// Print the resolved configuration as TOML on stdout.
    pub fn execute(self) -> Result<()> {
        scenario::read(&self.scenario, &self.set)
            .and_then(|c| c.to_toml())
            .map(|t| print!("{t}"))
    }
}

//! `ravs sim`: the closed-loop visual-servoing simulator.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use sim::{Metrics, Options, Scenario};
use std::path::PathBuf;
use std::process::ExitCode;

/// On or off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
}

/// Arguments of `ravs sim`.
#[derive(Args)]
pub struct SimArgs {
    /// A built-in scenario (A, B, C, visp-4pts, track-line, track-sine) or a scenario TOML file.
    #[arg(required_unless_present_any = ["list", "scenario_flag"], conflicts_with = "scenario_flag")]
    scenario: Option<String>,
    /// The scenario, as a flag: `ravs sim --scenario A` is `ravs sim A`.
    #[arg(long = "scenario", value_name = "SCENARIO")]
    scenario_flag: Option<String>,
    /// List the built-in scenarios.
    #[arg(long)]
    list: bool,
    /// The cell (robot, hand-eye, default camera and servo); the demo profile if absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Exact projections instead of the corners vision detects.
    #[arg(long)]
    ideal_features: bool,
    /// Feedforward of the estimated target motion (default: the scenario's choice).
    #[arg(long, value_enum)]
    compensation: Option<Switch>,
    /// Vision threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write PNG plots (error, joints, paths, velocity) into this directory.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Runs `ravs sim`.
pub fn run(a: SimArgs) -> Result<ExitCode> {
    if a.list {
        for (name, _) in sim::BUILT_IN {
            let s = Scenario::built_in(name).expect("built in");
            println!("{name:<12} {}", s.description);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let name = a.scenario.or(a.scenario_flag).expect("required unless --list");
    let scenario = match Scenario::built_in(&name) {
        Some(s) => s,
        None if name.ends_with(".toml") || std::path::Path::new(&name).exists() => Scenario::load(name.as_ref())?,
        None => anyhow::bail!("no scenario {name:?}: expected one of {} or a scenario file (.toml)", Scenario::names()),
    };
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    if a.threads == 0 {
        anyhow::bail!("--threads 0: expected at least one vision thread");
    }
    let options = Options {
        ideal_features: a.ideal_features,
        compensation: a.compensation.map(|c| c == Switch::On),
        threads: a.threads,
    };
    let trace = sim::simulate(&scenario, &cell, &options)?;
    let metrics = Metrics::of(&trace);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&metrics)?);
    } else {
        print!("{}", metrics.table());
    }
    if let Some(dir) = &a.plot {
        let files =
            sim::plot::write_all(&trace, &metrics, dir).with_context(|| format!("plots into {}", dir.display()))?;
        if !a.json {
            for f in files {
                println!("wrote {}", f.display());
            }
        }
    }
    if !metrics.bounds_exceeded.is_empty() {
        for e in &metrics.bounds_exceeded {
            eprintln!("error: scenario {}: {e}", metrics.scenario);
        }
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

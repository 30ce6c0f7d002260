//! `ravs config`: check a cell configuration, or print a shipped profile.

use anyhow::{Result, bail};
use clap::Subcommand;
use kinematics::RobotChain;
use std::path::PathBuf;
use std::process::ExitCode;

/// Configuration subcommands.
#[derive(Subcommand)]
pub enum ConfigCommand {
    /// Parse and validate a cell file (default: the built-in demo profile) and summarise it.
    Check {
        /// The TOML file.
        file: Option<PathBuf>,
    },
    /// Print a shipped profile: `demo` or `kr16`.
    Show {
        /// Profile name.
        profile: String,
    },
}

/// Runs a configuration subcommand.
pub fn run(c: ConfigCommand) -> Result<ExitCode> {
    match c {
        ConfigCommand::Check { file } => {
            let cfg = rt_config::load_or_demo(file.as_deref())?;
            let chain = cfg.robot.chain()?;
            // The bus chain as bring-up will use it: objects resolved, ESI files read.
            let plan = ethercat::plan::ChainPlan::from_cell(&cfg)?;
            let origin = file.map(|f| f.display().to_string()).unwrap_or_else(|| "built-in demo profile".into());
            println!("{origin}: valid");
            println!("  cell       {}", cfg.cell.name);
            println!(
                "  camera     {:?} {}x{} {:?} at {} Hz",
                cfg.camera.source, cfg.camera.width, cfg.camera.height, cfg.camera.format, cfg.camera.rate_hz
            );
            println!("  vision     {} σ={} on {:?}", cfg.vision.detector, cfg.vision.sigma, cfg.vision.device);
            let home = kinematics::Joints::from_fn(|i, _| cfg.robot.home_deg[i].to_radians());
            let p = chain.forward(&home).translation.vector;
            println!("  robot      6 joints; camera at home: ({:.3}, {:.3}, {:.3}) m", p.x, p.y, p.z);
            let drives = plan.slaves.iter().filter(|s| s.drive.is_some()).count();
            println!(
                "  bus        {} every {} µs; {} slaves, {drives} drives",
                cfg.bus.interface,
                cfg.bus.cycle_us,
                plan.slaves.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        ConfigCommand::Show { profile } => {
            let text = match profile.as_str() {
                "demo" => rt_config::DEMO,
                "kr16" => rt_config::KR16,
                other => bail!("no profile `{other}`: the shipped profiles are demo and kr16"),
            };
            print!("{text}");
            Ok(ExitCode::SUCCESS)
        }
    }
}

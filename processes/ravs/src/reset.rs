//! `ravs reset`: the operator's reset, as `ravs cmd reset`. Control clears a bus or drive fault
//! (configuring the bus again when slaves were lost); the drives stay disabled until enabled.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `ravs reset`.
#[derive(Args)]
pub struct ResetArgs {
    /// The cell configuration; the built-in demo profile when absent.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Sends the reset command to the running cell's control process and waits for its answer.
pub fn run(a: ResetArgs) -> Result<ExitCode> {
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let services = ipc::Services::open("operator", &cell)?;
    let mut op = ipc::Operator::new(&services)?;
    // A reset that configures the bus again takes up to a few seconds.
    crate::cmd::expect_accepted(&mut op, shm_schemas::CommandKind::Reset, Duration::from_secs(10))?;
    println!("reset: accepted; enable the drives with `ravs cmd enable`");
    Ok(ExitCode::SUCCESS)
}

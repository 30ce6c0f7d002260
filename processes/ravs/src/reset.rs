//! `ravs reset`: the operator's reset. Control clears a bus or drive fault (configuring the
//! bus again when slaves were lost) and enables the drives from where they stand.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ravs reset`.
#[derive(Args)]
pub struct ResetArgs {
    /// The cell configuration; the built-in demo profile when absent.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Sends the reset command to the running cell's control process.
pub fn run(a: ResetArgs) -> Result<ExitCode> {
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let services = ipc::Services::open("operator", &cell)?;
    let publisher =
        services.commands()?.publisher_builder().create().map_err(|e| anyhow::anyhow!("command publisher: {e:?}"))?;
    let mut c = shm_schemas::OperatorCommand::new(shm_schemas::CommandKind::Reset);
    c.sequence = ipc::clock::now_ns();
    publisher.send_copy(c).map_err(|e| anyhow::anyhow!("sending the reset: {e:?}"))?;
    println!("reset sent on {}", cell.services.commands);
    Ok(ExitCode::SUCCESS)
}

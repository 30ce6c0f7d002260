//! `ravs-control`: the control cycle.

use clap::Parser;

#[derive(Parser)]
#[command(name = "ravs-control", version, about = "Run the control cycle on the newest features and publish the robot state")]
struct Cli {
    #[command(flatten)]
    args: cell::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    cell::init_logging();
    let cli = Cli::parse();
    let shutdown = ipc::Shutdown::install()?;
    cell::control::run(&cli.args.cell()?, &shutdown, &mut cell::control::HoldLaw, cli.args.count)?;
    Ok(())
}

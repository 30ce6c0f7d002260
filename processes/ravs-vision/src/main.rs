//! `ravs-vision`: features from the newest frame.

use clap::Parser;

#[derive(Parser)]
#[command(name = "ravs-vision", version, about = "Detect edges and corners on each frame and publish the features")]
struct Cli {
    #[command(flatten)]
    args: cell::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    cell::init_logging();
    let cli = Cli::parse();
    let shutdown = ipc::Shutdown::install()?;
    cell::vision::run(&cli.args.cell()?, &shutdown, cli.args.count)?;
    Ok(())
}

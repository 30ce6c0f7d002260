//! `ravs-camera`: publishes frames into shared memory.

use clap::Parser;

#[derive(Parser)]
#[command(name = "ravs-camera", version, about = "Publish camera frames (synthetic or from images) into shared memory")]
struct Cli {
    #[command(flatten)]
    args: cell::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    cell::init_logging();
    let cli = Cli::parse();
    let shutdown = ipc::Shutdown::install()?;
    cell::camera::run(&cli.args.cell()?, &shutdown, cli.args.count)?;
    Ok(())
}

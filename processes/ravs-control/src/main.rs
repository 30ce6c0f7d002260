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
    let cell = cli.args.cell()?;
    let mut law: Box<dyn cell::control::Law> = match cell.control.law.as_str() {
        "ibvs" => Box::new(cell::servo_law::IbvsLaw::new(&cell)?),
        _ => Box::new(cell::control::HoldLaw),
    };
    cell::control::run(&cell, &shutdown, law.as_mut(), cli.args.count)?;
    Ok(())
}

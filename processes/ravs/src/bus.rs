//! `ravs bus`: the mock EtherCAT bus (up, down, fault injection) and what SOEM finds on the
//! configured interface (scan, optionally through OP and back).

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use ethercat::axes;
use ethercat::drives::{Drives, bring_up};
use mock_slave::bus::{self, BusNames};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// `ravs bus` subcommands.
#[derive(Subcommand)]
pub enum BusCommand {
    /// Create a network namespace with a veth pair and start the mock slaves behind it.
    Up(UpArgs),
    /// Stop the mock slaves and remove the namespace.
    Down(NameArgs),
    /// Show what SOEM finds on the cell's interface; with --op, run it through OP and back.
    Scan(ScanArgs),
    /// Inject a fault into the running mock (drop F | delay F US | lose N after M |
    /// stall MS | unplug N | plug N | fault N CODE | safeop N CODE | status).
    Fault(FaultArgs),
}

/// Which bus.
#[derive(Args)]
pub struct NameArgs {
    /// Cell configuration (TOML); its bus.interface `ravs-NAME0` names the bus.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Bus name (instead of the one the configuration's interface gives).
    #[arg(long)]
    name: Option<String>,
}

/// Arguments of `ravs bus up`.
#[derive(Args)]
pub struct UpArgs {
    #[command(flatten)]
    which: NameArgs,
    #[command(flatten)]
    mock: mock_slave::options::MockOptions,
}

/// Arguments of `ravs bus scan`.
#[derive(Args)]
pub struct ScanArgs {
    /// Cell configuration (TOML); default: the built-in demo cell.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Interface (instead of the configuration's bus.interface).
    #[arg(long)]
    interface: Option<String>,
    /// Bring the bus to OP, run cycles for --seconds, and back to INIT.
    #[arg(long)]
    op: bool,
    /// Seconds of cycles with --op.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
}

/// Arguments of `ravs bus fault`.
#[derive(Args)]
pub struct FaultArgs {
    #[command(flatten)]
    which: NameArgs,
    /// The command, e.g. "unplug 3".
    command: String,
}

fn cell(config: &Option<PathBuf>) -> Result<rt_config::CellConfig> {
    Ok(rt_config::load_or_demo(config.as_deref())?)
}

/// Places the mock as `ravs run` does for `cell`: at the control cycle's priority, as hardware
/// answers regardless of load, on the CPUs control does not use.
pub fn place_for(mock: &mut mock_slave::options::MockOptions, cell: &rt_config::CellConfig) {
    let control = &cell.processes.control.cpus;
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    mock.priority = Some(cell.processes.control.priority);
    mock.cpus = if control.is_empty() { Vec::new() } else { (0..n).filter(|c| !control.contains(c)).collect() };
}

fn names(which: &NameArgs) -> Result<BusNames> {
    if let Some(n) = &which.name {
        return Ok(BusNames::new(n)?);
    }
    let cell = cell(&which.config)?;
    BusNames::for_interface(&cell.bus.interface).with_context(|| {
        format!("bus.interface {:?} is not a mock bus interface (ravs-NAME0); give --name", cell.bus.interface)
    })
}

/// Runs a `ravs bus` subcommand.
pub fn run(c: BusCommand) -> Result<ExitCode> {
    match c {
        BusCommand::Up(a) => {
            let n = names(&a.which)?;
            let cell = cell(&a.which.config)?;
            let mut mock = a.mock;
            mock.check().map_err(anyhow::Error::msg)?;
            if mock.positions.is_empty() {
                // The drives' encoders read the cell's home pose.
                mock.positions = axes::home_counts(&cell)?.to_vec();
            }
            if mock.priority.is_none() && mock.cpus.is_empty() {
                place_for(&mut mock, &cell);
            }
            let args = mock.to_args();
            let exe = std::env::current_exe()?.parent().context("locating ravs-mock-slave")?.join("ravs-mock-slave");
            bus::up(&n, &exe, &args)?;
            println!(
                "mock bus up: {} slaves ({}) behind {} (namespace {}); master interface {}; control {}",
                mock.profiles().map_err(anyhow::Error::msg)?.len(),
                mock.slaves,
                n.slave,
                n.netns,
                n.master,
                n.control.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        BusCommand::Down(w) => {
            let n = names(&w)?;
            bus::down(&n)?;
            println!("mock bus {} down", n.netns);
            Ok(ExitCode::SUCCESS)
        }
        BusCommand::Fault(a) => {
            let n = names(&a.which)?;
            let answer = mock_slave::send_command(&n.control, &a.command)
                .with_context(|| format!("mock bus control socket {}", n.control.display()))?;
            println!("{answer}");
            Ok(ExitCode::SUCCESS)
        }
        BusCommand::Scan(a) => scan(a),
    }
}

fn scan(a: ScanArgs) -> Result<ExitCode> {
    let cell = cell(&a.config)?;
    let interface = a.interface.clone().unwrap_or(cell.bus.interface.clone());
    let mut m = ethercat::Master::open(&interface)?;
    let found = m.scan()?;
    println!("{} slaves on {interface}:", found.len());
    println!(
        "{:>3}  {:<26} {:>10} {:>10} {:>10}  {:<10} {:>4}",
        "pos", "name", "vendor", "product", "revision", "state", "DC"
    );
    for s in &found {
        println!(
            "{:>3}  {:<26} {:#010x} {:#010x} {:#010x}  {:<10} {:>4}",
            s.position,
            s.name,
            s.vendor,
            s.product,
            s.revision,
            ethercat::master::al_state_text(s.state),
            if s.dc { "yes" } else { "no" }
        );
    }
    if !a.op {
        return Ok(ExitCode::SUCCESS);
    }
    drop(m);
    let b = &cell.bus;
    let cycle_ns = b.cycle_us * 1000;
    let plan = ethercat::plan::ChainPlan::from_cell(&cell)?;
    let master = bring_up(&interface, &plan, cycle_ns, |step| println!("  {step}"))?;
    for s in master.slaves() {
        println!("  slave {}: {} output bytes, {} input bytes", s.position, s.output_bytes, s.input_bytes);
    }
    let mut drives = Drives::new(master, plan, axes::from_cell(&cell)?, cycle_ns, b.fault_cycles)?;
    // `--op` is the bus engineer's explicit request to enable the drives (they hold still).
    drives.set_enabled(true);
    let start = Instant::now();
    let mut periodic = realtime::Periodic::new(cycle_ns as u64, ipc::clock::now_ns());
    let mut cycles = 0u64;
    let mut enabled_at = None;
    while start.elapsed().as_secs_f64() < a.seconds {
        let out = drives.cycle(&[0.0; 6]);
        if let Some(f) = &out.fault {
            bail!("{f}");
        }
        if out.ready && enabled_at.is_none() {
            enabled_at = Some(cycles);
            println!("  drives enabled (CiA 402 operation enabled, CSP) after {cycles} cycles");
        }
        cycles += 1;
        periodic.wait(ipc::clock::now_ns());
    }
    let rt = ethercat::timing::Timing::summary(&drives.timing.roundtrip);
    println!(
        "  {cycles} cycles, {} with a wrong working counter; round trip median {:.0} µs, p99 {:.0} µs",
        drives.all_lost_cycles(),
        rt.p50,
        rt.p99
    );
    if enabled_at.is_none() {
        bail!("the drives did not reach operation enabled: {:?}", drives.states());
    }
    drives.stop();
    println!("  drives switched off, INIT");
    Ok(ExitCode::SUCCESS)
}

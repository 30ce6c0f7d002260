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
    /// stall MS | unplug N | plug N | fault N CODE | safeop N CODE | input N BITS | status).
    Fault(FaultArgs),
    /// The PDO mapping each slave reports over CoE (in PRE-OP), as a table or JSON.
    Pdos(PdosArgs),
    /// Read or write an object of a slave over CoE (in PRE-OP).
    #[command(subcommand)]
    Sdo(SdoOp),
    /// What a slave's SII says: identity, name, mailbox and protocols, CoE details, DC.
    Sii(SiiArgs),
    /// The devices of an ESI file (ETG.2000 XML): identity, PDOs, mailbox, DC modes.
    Esi(EsiArgs),
}

impl BusCommand {
    /// A subcommand that prints what it read and ends (see `Command::is_report`); `up`
    /// starts the mock's services, `down` and `fault` act on them.
    pub fn is_report(&self) -> bool {
        match self {
            BusCommand::Scan(_)
            | BusCommand::Pdos(_)
            | BusCommand::Sdo(_)
            | BusCommand::Sii(_)
            | BusCommand::Esi(_) => true,
            BusCommand::Up(_) | BusCommand::Down(_) | BusCommand::Fault(_) => false,
        }
    }
}

/// Arguments of `ravs bus esi`.
#[derive(Args)]
pub struct EsiArgs {
    /// The ESI file.
    file: PathBuf,
    /// As JSON.
    #[arg(long)]
    json: bool,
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
        BusCommand::Pdos(a) => pdos(a),
        BusCommand::Sdo(op) => sdo(op),
        BusCommand::Sii(a) => sii(a),
        BusCommand::Esi(a) => esi_list(a),
    }
}

fn scan(a: ScanArgs) -> Result<ExitCode> {
    let cell = cell(&a.config)?;
    let interface = a.interface.clone().unwrap_or(cell.bus.interface.clone());
    let mut m = ethercat::Master::open(&interface)?;
    let found = m.scan()?;
    println!("{} slaves on {interface}:", found.len());
    let w = found.iter().map(|s| s.name.chars().count()).max().unwrap_or(0).max(4);
    println!(
        "{:>3}  {:<w$} {:>10} {:>10} {:>10}  {:<10} {:>4}",
        "pos", "name", "vendor", "product", "revision", "state", "DC"
    );
    for s in &found {
        println!(
            "{:>3}  {:<w$} {:#010x} {:#010x} {:#010x}  {:<10} {:>4}",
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
    for (name, output, on) in drives.signals() {
        println!("  {} {name}: {}", if output { "output" } else { "input" }, if on { "on" } else { "off" });
    }
    if enabled_at.is_none() {
        bail!("the drives did not reach operation enabled: {:?}", drives.states());
    }
    drives.stop();
    println!("  drives switched off, INIT");
    Ok(ExitCode::SUCCESS)
}

/// Which bus a tool talks to.
#[derive(Args)]
pub struct Target {
    /// Cell configuration (TOML); default: the built-in demo cell.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Interface (instead of the configuration's bus.interface).
    #[arg(long)]
    interface: Option<String>,
}

/// Arguments of `ravs bus pdos`.
#[derive(Args)]
pub struct PdosArgs {
    #[command(flatten)]
    target: Target,
    /// Only this slave (from 1).
    #[arg(long)]
    slave: Option<usize>,
    /// As JSON.
    #[arg(long)]
    json: bool,
}

/// `ravs bus sdo` operations.
#[derive(Subcommand)]
pub enum SdoOp {
    /// Read an object: `ravs bus sdo read 3 0x6061:00 --type i8`.
    Read {
        #[command(flatten)]
        target: Target,
        /// Slave position, from 1.
        slave: usize,
        /// Object as INDEX:SUB (hex), e.g. 0x6064:00.
        object: rt_config::ObjectEntry,
        /// Its type: i8, u8, i16, u16, i32, u32.
        #[arg(long = "type", default_value = "u32")]
        kind: rt_config::SdoType,
    },
    /// Write an object: `ravs bus sdo write 3 0x6065:00 u32 100000`.
    Write {
        #[command(flatten)]
        target: Target,
        /// Slave position, from 1.
        slave: usize,
        /// Object as INDEX:SUB (hex).
        object: rt_config::ObjectEntry,
        /// Its type: i8, u8, i16, u16, i32, u32.
        kind: rt_config::SdoType,
        /// The value (decimal, or hex with 0x).
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
}

/// Arguments of `ravs bus sii`.
#[derive(Args)]
pub struct SiiArgs {
    #[command(flatten)]
    target: Target,
    /// Slave position, from 1.
    slave: usize,
}

/// A master on the target's bus with its slaves scanned and in PRE-OP (mailboxes up).
fn pre_op(t: &Target) -> Result<(ethercat::Master, String)> {
    let cell = cell(&t.config)?;
    let interface = t.interface.clone().unwrap_or(cell.bus.interface.clone());
    let mut m = ethercat::Master::open(&interface)?;
    m.scan()?;
    m.request_state(ethercat::AlState::PreOp, 2_000_000)?;
    Ok((m, interface))
}

fn slave_in(m: &ethercat::Master, slave: usize) -> Result<ethercat::SlaveInfo> {
    if !(1..=m.slave_count()).contains(&slave) {
        bail!("slave {slave}: the bus holds {} slaves (positions 1..={})", m.slave_count(), m.slave_count());
    }
    Ok(m.slave(slave))
}

fn pdos(a: PdosArgs) -> Result<ExitCode> {
    let (mut m, interface) = pre_op(&a.target)?;
    let slaves: Vec<_> = match a.slave {
        Some(n) => vec![slave_in(&m, n)?],
        None => m.slaves(),
    };
    let mut json = Vec::new();
    if !a.json {
        println!("PDO mapping each slave reports on {interface} (PRE-OP):");
    }
    for s in slaves {
        if !s.coe() {
            if a.json {
                json.push(serde_json::json!({ "position": s.position, "name": s.name, "coe": false }));
            } else {
                println!(
                    "slave {} ({}): no CoE mailbox: its process data is what its SII describes",
                    s.position, s.name
                );
            }
            continue;
        }
        let mapping = ethercat::coe::read(&mut m, s.position)?;
        use cia402::mapping::Mapping;
        let (rx_bits, tx_bits) = (Mapping::bits(&mapping.rx), Mapping::bits(&mapping.tx));
        if a.json {
            let dir = |pdos: &[cia402::mapping::Pdo]| {
                pdos.iter()
                    .map(|p| {
                        let entries = Mapping::placed(pdos).filter(|(pdo, ..)| *pdo == p.index);
                        serde_json::json!({
                            "pdo": format!("{:#06x}", p.index),
                            "entries": entries.map(|(_, offset, e)| serde_json::json!({
                                "index": format!("{:#06x}", e.index), "sub": e.sub, "bits": e.bits,
                                "bit_offset": offset, "name": cia402::objects::name(e.index),
                            })).collect::<Vec<_>>(),
                        })
                    })
                    .collect::<Vec<_>>()
            };
            json.push(serde_json::json!({
                "position": s.position, "name": s.name, "coe": true,
                "output_bits": rx_bits, "input_bits": tx_bits, "rx": dir(&mapping.rx), "tx": dir(&mapping.tx),
            }));
            continue;
        }
        println!(
            "slave {} ({}): {} output bytes, {} input bytes",
            s.position,
            s.name,
            rx_bits.div_ceil(8),
            tx_bits.div_ceil(8)
        );
        for (what, pdos) in [("SM2 outputs, RxPDO", &mapping.rx), ("SM3 inputs, TxPDO", &mapping.tx)] {
            for p in pdos.iter() {
                println!("  {what} {:#06x}", p.index);
                for (_, offset, e) in Mapping::placed(pdos).filter(|(pdo, ..)| *pdo == p.index) {
                    println!("    bit {offset:>4}  {e}");
                }
            }
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&json)?);
    }
    Ok(ExitCode::SUCCESS)
}

/// A value of `kind` from the low bytes of `raw`, sign-extended where the type is signed.
fn typed(raw: u32, kind: rt_config::SdoType) -> i64 {
    use rt_config::SdoType::*;
    match kind {
        I8 => raw as u8 as i8 as i64,
        U8 => raw as u8 as i64,
        I16 => raw as u16 as i16 as i64,
        U16 => raw as u16 as i64,
        I32 => raw as i32 as i64,
        U32 => raw as i64,
    }
}

fn sdo(op: SdoOp) -> Result<ExitCode> {
    match op {
        SdoOp::Read { target, slave, object, kind } => {
            let (mut m, _) = pre_op(&target)?;
            slave_in(&m, slave)?;
            let raw = m.sdo_read(slave, object.index, object.sub)?;
            let v = typed(raw, kind);
            let hex = raw & (u32::MAX >> (32 - 8 * kind.bytes() as u32));
            println!("slave {slave} {:#06x}:{:02x} = {v} ({hex:#x}, {kind})", object.index, object.sub);
        }
        SdoOp::Write { target, slave, object, kind, value } => {
            let v = match value.strip_prefix("0x") {
                Some(h) => i64::from_str_radix(h, 16).ok(),
                None => value.parse::<i64>().ok(),
            }
            .filter(|v| kind.holds(*v))
            .with_context(|| format!("value {value:?}: expected a number that fits {kind}"))?;
            let (mut m, _) = pre_op(&target)?;
            slave_in(&m, slave)?;
            let bytes = (v as u32).to_le_bytes();
            m.sdo_write(slave, object.index, object.sub, &bytes[..kind.bytes()])?;
            let back = typed(m.sdo_read(slave, object.index, object.sub)?, kind);
            println!("slave {slave} {:#06x}:{:02x} = {v} written, reads back {back}", object.index, object.sub);
            if back != v {
                bail!("slave {slave} {:#06x}:{:02x}: wrote {v}, reads back {back}", object.index, object.sub);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn sii(a: SiiArgs) -> Result<ExitCode> {
    let (mut m, _) = pre_op(&a.target)?;
    let s = slave_in(&m, a.slave)?;
    println!("slave {} ({})", s.position, s.name);
    println!("  vendor {:#010x}  product {:#010x}  revision {:#010x}", s.vendor, s.product, s.revision);
    println!("  station address {:#06x}, distributed clocks: {}", s.station, if s.dc { "yes" } else { "no" });
    if s.mailbox == 0 {
        println!("  mailbox: none");
    } else {
        println!("  mailbox: {} bytes, protocols {}", s.mailbox, s.protocol_names());
    }
    if s.coe() {
        let d = s.coe_details;
        let flags: Vec<&str> =
            [(0, "SDO"), (1, "SDO information"), (2, "PDO assign"), (3, "PDO configuration"), (5, "complete access")]
                .iter()
                .filter(|(b, _)| d & (1 << b) != 0)
                .map(|(_, n)| *n)
                .collect();
        println!("  CoE: {}", flags.join(", "));
        if let Ok(serial) = m.sdo_read(s.position, 0x1018, 4) {
            println!("  serial number {serial} (0x1018:04)");
        }
    }
    println!("  state {}", ethercat::master::al_state_text(s.state));
    Ok(ExitCode::SUCCESS)
}

fn esi_list(a: EsiArgs) -> Result<ExitCode> {
    let f = esi::load(&a.file)?;
    let pdos = |l: &[esi::Pdo]| {
        l.iter()
            .map(|p| {
                serde_json::json!({
                    "index": format!("{:#06x}", p.index), "name": p.name, "fixed": p.fixed,
                    "mandatory": p.mandatory, "sm": p.sm,
                    "entries": p.entries.iter().map(|e| serde_json::json!({
                        "index": format!("{:#06x}", e.index), "sub": e.sub, "bits": e.bits, "name": e.name,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect::<Vec<_>>()
    };
    if a.json {
        let devices: Vec<_> = f
            .devices
            .iter()
            .map(|d| {
                serde_json::json!({
                    "type": d.type_name, "name": d.name, "vendor": format!("{:#010x}", f.vendor),
                    "product": format!("{:#010x}", d.product), "revision": format!("{:#010x}", d.revision),
                    "protocols": d.protocols,
                    "coe": d.coe.map(|c| serde_json::json!({"sdo_info": c.sdo_info, "pdo_assign": c.pdo_assign,
                        "pdo_config": c.pdo_config, "complete_access": c.complete_access})),
                    "dc": d.dc.iter().map(|m| serde_json::json!({"name": m.name, "description": m.description,
                        "assign_activate": format!("{:#06x}", m.assign_activate)})).collect::<Vec<_>>(),
                    "rx": pdos(&d.rx), "tx": pdos(&d.tx),
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&devices)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{}: vendor {:#010x} ({}), {} devices", a.file.display(), f.vendor, f.vendor_name, f.devices.len());
    for d in &f.devices {
        println!("{} ({}): product {:#010x}, revision {:#010x}", d.type_name, d.name, d.product, d.revision);
        let mbx = if d.protocols.is_empty() { "none".to_string() } else { d.protocols.join(", ") };
        println!("  mailbox: {mbx}");
        if let Some(c) = d.coe {
            println!(
                "  CoE: SDO information {}, PDO assign {}, PDO configuration {}, complete access {}",
                c.sdo_info, c.pdo_assign, c.pdo_config, c.complete_access
            );
        }
        for m in &d.dc {
            println!("  DC mode {} ({}): AssignActivate {:#06x}", m.name, m.description, m.assign_activate);
        }
        for (dir, list) in [("RxPDO", &d.rx), ("TxPDO", &d.tx)] {
            for p in list.iter() {
                let sm = p.sm.map_or("not assigned by default".to_string(), |s| format!("SM{s}"));
                let fixed = if p.fixed { ", fixed" } else { "" };
                println!("  {dir} {:#06x} {} ({sm}{fixed})", p.index, p.name);
                for e in &p.entries {
                    println!("    {:#06x}:{:02x}/{:<2} {}", e.index, e.sub, e.bits, e.name);
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

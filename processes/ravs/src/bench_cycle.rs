//! `ravs bench cycle`: the real 1 kHz cycle against the bus (the mock's, or a real one): a
//! dedicated thread with the control process's scheduling, the joint limiter and the drives'
//! CSP exchange each cycle, timed into histograms.

use anyhow::{Context, Result, bail};
use clap::Args;
use ethercat::drives::{Drives, bring_up};
use ethercat::plan::ChainPlan;
use ethercat::timing::{Summary, Timing};
use kinematics::RobotChain;
use kinematics::{Joints, Limiter};
use realtime::Periodic;
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ravs bench cycle`.
#[derive(Args)]
pub struct CycleArgs {
    /// Cell configuration (TOML); default: the built-in demo cell (the mock bus).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Interface (instead of the configuration's bus.interface).
    #[arg(long)]
    interface: Option<String>,
    /// Seconds of cycles.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// SCHED_FIFO priority of the cycle thread (0: the normal scheduler).
    #[arg(long, default_value_t = 80)]
    priority: u8,
    /// CPU to pin the cycle thread to.
    #[arg(long)]
    cpu: Option<usize>,
    /// Wrong working counters in a row before the fault reaction (a VM stalls for a few ms
    /// now and then; the benchmark counts lost cycles rather than stop on them).
    #[arg(long, default_value_t = 50)]
    fault_cycles: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Percentiles {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

impl From<Summary> for Percentiles {
    fn from(s: Summary) -> Self {
        Self { p50: s.p50, p99: s.p99, p999: s.p999, max: s.max }
    }
}

#[derive(Serialize)]
struct Report {
    cycles: u64,
    overruns: u64,
    lost_cycles: u64,
    wakeup_latency_us: Percentiles,
    bus_roundtrip_us: Percentiles,
    compute_us: Percentiles,
}

/// Runs the benchmark.
pub fn run(a: CycleArgs) -> Result<ExitCode> {
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    if !(a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!("--seconds {} out of range (0, 3600]", a.seconds);
    }
    let interface = a.interface.clone().unwrap_or(cell.bus.interface.clone());
    let b = &cell.bus;
    let cycle_ns = b.cycle_us * 1000;
    let plan = ChainPlan::from_cell(&cell)?;
    let master = bring_up(&interface, &plan, cycle_ns, |s| tracing::info!("bus: {s}"))
        .with_context(|| format!("bringing up the bus on {interface}"))?;
    let chain = cell.robot.chain()?;
    let limiter = Limiter::new(*chain.limits(), cycle_ns as f64 * 1e-9)?;
    let axes = ethercat::axes::from_cell(&cell)?;
    let mut drives = Drives::new(master, plan, axes, cycle_ns, a.fault_cycles)?;
    // The benchmark moves the joints: it asks for the drives to be enabled, as an operator would.
    drives.set_enabled(true);
    let cycles = (a.seconds * 1e9 / cycle_ns as f64) as u64;
    let scheduling = rt_config::Scheduling { cpus: a.cpu.into_iter().collect(), priority: a.priority };
    let report = std::thread::scope(|s| {
        s.spawn(|| {
            realtime::apply("bench cycle", &scheduling);
            let mut t = Timing::new();
            let (mut q, mut qd) = (Joints::from_row_slice(&drives.setpoints()), Joints::zeros());
            let mut periodic = Periodic::new(cycle_ns as u64, ipc::clock::now_ns());
            for k in 0..cycles {
                let woke = ipc::clock::now_ns();
                Timing::record(&mut t.wakeup, woke.saturating_sub(periodic.deadline_ns()));
                // A slow sweep of every joint, as servoing asks, through the same limiter.
                let phase = k as f64 * cycle_ns as f64 * 1e-9 * std::f64::consts::TAU / 4.0;
                let want = Joints::from_fn(|i, _| 0.05 * phase.sin() * (1.0 + i as f64 * 0.1));
                let (limited, _) = limiter.limit(&q, &qd, &want);
                qd = limited;
                let out = drives.cycle(&qd.into());
                q = Joints::from_row_slice(&out.q);
                if !out.ready {
                    qd = Joints::zeros();
                }
                let done = ipc::clock::now_ns();
                Timing::record(&mut t.compute, (done - woke).saturating_sub(out.roundtrip_ns));
                periodic.wait(done);
            }
            t.overruns = periodic.overruns;
            t
        })
        .join()
    });
    let t = report.map_err(|_| anyhow::anyhow!("the cycle thread panicked"))?;
    if let Some(f) = drives.fault() {
        bail!("the bus faulted during the benchmark: {f}");
    }
    let r = Report {
        cycles,
        overruns: t.overruns,
        lost_cycles: drives.all_lost_cycles(),
        wakeup_latency_us: Timing::summary(&t.wakeup).into(),
        bus_roundtrip_us: Timing::summary(&drives.timing.roundtrip).into(),
        compute_us: Timing::summary(&t.compute).into(),
    };
    drives.stop();
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{} cycles of {} µs on {interface}, priority {}: {} overruns, {} with a wrong working counter",
            r.cycles, b.cycle_us, a.priority, r.overruns, r.lost_cycles
        );
        println!("{:<18} {:>9} {:>9} {:>9} {:>9}", "µs", "p50", "p99", "p99.9", "max");
        for (name, p) in [
            ("wake-up latency", &r.wakeup_latency_us),
            ("bus round trip", &r.bus_roundtrip_us),
            ("compute", &r.compute_us),
        ] {
            println!("{name:<18} {:>9.1} {:>9.1} {:>9.1} {:>9.1}", p.p50, p.p99, p.p999, p.max);
        }
    }
    Ok(ExitCode::SUCCESS)
}

//! `ravs-mock-slave`'s library: a chain of software EtherCAT slaves (by default six CiA 402
//! drives, one per joint) that answers real EtherCAT frames on a raw socket, so that the tests
//! exercise SOEM itself. Faults can be injected from the command line or a control socket.

#![warn(missing_docs)]

pub mod bus;
pub mod chain;
pub mod coe;
pub mod drive;
pub mod esc;
pub mod faults;
pub mod layout;
pub mod options;
pub mod profile;
pub mod sii;
pub mod socket;

use chain::Chain;
use drive::Drive;
use esc::Esc;
use faults::Command;
use profile::Spec;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sii::Identity;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// How the mock is set up.
#[derive(Clone, Debug)]
pub struct MockConfig {
    /// Interface to answer on.
    pub interface: String,
    /// The slaves, in wiring order.
    pub slaves: Vec<Spec>,
    /// A slave (from 1) that reports a wrong product code.
    pub wrong_identity: Option<usize>,
    /// Initial position of each drive, counts, in the order of the drives (missing ones start
    /// at 0).
    pub positions: Vec<i32>,
    /// Time constant of the position lag, s.
    pub lag_s: f64,
    /// Following error window, counts.
    pub following_window: u32,
    /// Fraction of frames dropped.
    pub drop: f64,
    /// Fraction of frames delayed, and by how much.
    pub delay: (f64, u64),
    /// Seed of the drop/delay choice.
    pub seed: u64,
    /// Control socket path.
    pub control: Option<PathBuf>,
    /// Spin on the socket instead of sleeping in it: answers in microseconds instead of the
    /// scheduler's wake-up time, at the cost of a busy core (on a machine with cores to spare).
    pub busy_poll: bool,
    /// Frames that waited longer than this in the socket are not answered (zero: all are).
    pub max_queued: Duration,
}

/// What went wrong running the mock.
#[derive(Debug, Error)]
pub enum MockError {
    /// The raw socket could not be opened or used.
    #[error("interface {interface}: {source}")]
    Socket {
        /// The network interface.
        interface: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The control socket could not be created.
    #[error("control socket {path}: {source}")]
    Control {
        /// The path.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Counts of what the mock did.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counters {
    /// Frames answered.
    pub answered: u64,
    /// Frames dropped on purpose.
    pub dropped: u64,
    /// Frames delayed on purpose.
    pub delayed: u64,
    /// Frames refused as malformed.
    pub malformed: u64,
    /// Frames not answered because they waited too long for the mock (see `max_queued`).
    pub stale: u64,
}

/// Slave `i` (from 0) of the chain as it powers on, its drive (if any) at `position`.
fn slave_at(cfg: &MockConfig, i: usize, position: i32) -> Esc {
    let spec = &cfg.slaves[i];
    let mut id: Identity = spec.identity;
    id.serial = i as u32 + 1;
    if cfg.wrong_identity == Some(i + 1) {
        id.product = id.product.wrapping_add(1);
    }
    Esc::new(spec, id, Drive::new(position, cfg.lag_s, cfg.following_window), 1_000_000 * (i as u64 + 1))
}

/// Builds the chain `cfg` describes: the n-th drive starts at `cfg.positions[n]`.
pub fn chain(cfg: &MockConfig) -> Chain {
    let mut drives = 0;
    Chain::new(
        (0..cfg.slaves.len())
            .map(|i| {
                let position = cfg.positions.get(drives).copied().unwrap_or(0);
                drives += cfg.slaves[i].profile.is_drive() as usize;
                slave_at(cfg, i, position)
            })
            .collect(),
    )
}

type Request = (Command, mpsc::Sender<String>);

/// Answers frames on `cfg.interface` until `stop` is set.
pub fn run(cfg: &MockConfig, stop: &AtomicBool) -> Result<Counters, MockError> {
    let sock_err = |source| MockError::Socket { interface: cfg.interface.clone(), source };
    let sock = socket::RawSocket::open(&cfg.interface, Duration::from_millis(20)).map_err(sock_err)?;
    let (tx, rx) = mpsc::channel::<Request>();
    let stop_control = Arc::new(AtomicBool::new(false));
    if let Some(path) = &cfg.control {
        let _ = std::fs::remove_file(path);
        let listener = UnixListener::bind(path).map_err(|source| MockError::Control { path: path.clone(), source })?;
        let (slaves, stop_c) = (cfg.slaves.len(), stop_control.clone());
        std::thread::spawn(move || serve_control(listener, slaves, tx, &stop_c));
    }
    let mut chain = chain(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut injected = Injected { drop: cfg.drop, delay: cfg.delay, lose: (0, 0) };
    let mut n = Counters::default();
    let start = Instant::now();
    let mut buf = [0u8; 1600];
    tracing::info!(interface = %cfg.interface, slaves = cfg.slaves.len(), "mock slaves answering");
    while !stop.load(Ordering::Relaxed) {
        while let Ok((command, reply)) = rx.try_recv() {
            let answer = apply(cfg, &mut chain, &command, &mut injected, &n);
            tracing::info!(?command, %answer, "fault injection");
            let _ = reply.send(answer);
            if let Command::Stall(ms) = command {
                std::thread::sleep(Duration::from_millis(ms));
            }
        }
        let len = match sock.recv(&mut buf, !cfg.busy_poll) {
            Ok(Some((len, queued))) => {
                // A hardware ESC forwards a frame within microseconds. One that sat behind a
                // stalled mock is one the wire would have lost: answered now, its reply could
                // reach the master so late that its index (one of 16) stands for a newer frame.
                if !cfg.max_queued.is_zero() && queued > cfg.max_queued {
                    n.stale += 1;
                    continue;
                }
                len
            }
            Ok(None) => {
                // Spinning at a real-time priority: let the control-socket thread (same
                // priority, same CPUs) in between polls.
                if cfg.busy_poll {
                    std::thread::yield_now();
                }
                continue;
            }
            Err(e) => return Err(sock_err(e)),
        };
        if injected.lose.0 > 0 {
            injected.lose.0 -= 1;
        } else if injected.lose.1 > 0 {
            injected.lose.1 -= 1;
            n.dropped += 1;
            continue;
        }
        let (drop, delay) = (injected.drop, injected.delay);
        if drop > 0.0 && rng.random::<f64>() < drop {
            n.dropped += 1;
            continue;
        }
        if delay.0 > 0.0 && rng.random::<f64>() < delay.0 {
            n.delayed += 1;
            hold_until(Instant::now() + Duration::from_micros(delay.1));
        }
        let now_ns = start.elapsed().as_nanos() as u64;
        match chain.process(&mut buf[..len], now_ns) {
            Ok(()) => {
                sock.send(&buf[..len]).map_err(sock_err)?;
                n.answered += 1;
            }
            Err(e) => {
                n.malformed += 1;
                tracing::warn!(malformed = n.malformed, "frame refused: {e}");
            }
        }
    }
    stop_control.store(true, Ordering::Relaxed);
    if let Some(path) = &cfg.control {
        let _ = std::fs::remove_file(path);
    }
    Ok(n)
}

/// The frame faults in force.
struct Injected {
    drop: f64,
    delay: (f64, u64),
    /// `lose N after M`: frames still to let through, then frames to lose.
    lose: (u64, u64),
}

fn apply(cfg: &MockConfig, chain: &mut Chain, command: &Command, injected: &mut Injected, n: &Counters) -> String {
    let count = cfg.slaves.len();
    match *command {
        Command::Drop(f) => injected.drop = f,
        Command::Delay(f, us) => injected.delay = (f, us),
        Command::Lose { count, after } => injected.lose = (after, count),
        Command::Unplug(s) => chain.plugged = chain.plugged.min(s - 1),
        Command::Plug(s) => {
            // Everything from s on comes back power-cycled (the encoders are absolute).
            for i in chain.plugged.max(s - 1)..count {
                let position = chain.slaves[i].drive().map_or(0, |d| d.tx().position);
                chain.slaves[i] = slave_at(cfg, i, position);
            }
            chain.plugged = count;
        }
        Command::DriveFault(s, code) => match chain.slaves[s - 1].drive_mut() {
            Some(d) => d.fault(code),
            None => return format!("error: slave {s} is a {}, not a drive", cfg.slaves[s - 1].label),
        },
        Command::SafeOp(s, code) => chain.slaves[s - 1].fall_back(esc::al::SAFEOP, code),
        Command::Input(s, bits) => match &mut chain.slaves[s - 1].app {
            esc::App::Io { inputs, .. } => *inputs = bits,
            _ => return format!("error: slave {s} is a {}, not an I/O terminal", cfg.slaves[s - 1].label),
        },
        Command::Stall(_) | Command::Status => {}
    }
    let mut out = format!(
        "ok plugged {}/{count} answered {} dropped {} delayed {} malformed {} stale {}",
        chain.plugged, n.answered, n.dropped, n.delayed, n.malformed, n.stale
    );
    for (i, s) in chain.slaves.iter().enumerate() {
        let (state, code) = s.al();
        out += &format!("; {}: {} al {state} code {code:#06x}", i + 1, s.profile().name());
        match &s.app {
            esc::App::Drive(d) => {
                let tx = d.0.tx();
                out += &format!(" drive {} position {} error {:#06x}", d.0.state(), tx.position, tx.error_code);
            }
            esc::App::Io { outputs, inputs } => out += &format!(" outputs {outputs:#04x} inputs {inputs:#04x}"),
            esc::App::Coupler => {}
        }
    }
    out
}

fn serve_control(listener: UnixListener, slaves: usize, tx: mpsc::Sender<Request>, stop: &AtomicBool) {
    for stream in listener.incoming() {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let Ok(stream) = stream else { continue };
        let answer = |stream: &UnixStream| -> std::io::Result<()> {
            let mut line = String::new();
            BufReader::new(stream).read_line(&mut line)?;
            let reply = match Command::parse(line.trim(), slaves) {
                Ok(c) => {
                    let (rtx, rrx) = mpsc::channel();
                    if tx.send((c, rtx)).is_err() {
                        return Ok(());
                    }
                    rrx.recv_timeout(Duration::from_secs(2))
                        .unwrap_or_else(|_| "error: the frame loop did not answer".into())
                }
                Err(e) => format!("error: {e}"),
            };
            let mut w = stream;
            writeln!(w, "{reply}")
        };
        if let Err(e) = answer(&stream) {
            tracing::warn!("control connection: {e}");
        }
    }
}

/// Sends one command to a running mock's control socket; returns its answer.
pub fn send_command(path: &std::path::Path, command: &str) -> std::io::Result<String> {
    let mut s = UnixStream::connect(path)?;
    s.set_read_timeout(Some(Duration::from_secs(5)))?;
    writeln!(s, "{command}")?;
    let mut line = String::new();
    BufReader::new(&s).read_line(&mut line)?;
    let line = line.trim_end().to_string();
    match line.strip_prefix("error: ") {
        Some(e) => Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string())),
        None => Ok(line),
    }
}

/// Holds a frame until `deadline`: sleeping while more than 2 ms are left, then spinning, so
/// that the master sees the delay a fault command asked for and not the host's timer slack (on
/// a VM a 300 µs sleep can take 600 µs median and over 1 ms one time in ten).
fn hold_until(deadline: Instant) {
    const SPIN: Duration = Duration::from_millis(2);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return;
        }
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::hint::spin_loop();
        }
    }
}

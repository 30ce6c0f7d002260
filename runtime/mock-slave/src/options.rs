//! The mock's command-line options, shared by `ravs-mock-slave` and `ravs bus up` (which
//! forwards them), with their checks.

use crate::MockConfig;
use crate::profile::{Spec, parse_chain};
use std::path::PathBuf;

/// How the mock's drives behave and what faults it injects.
#[derive(clap::Args, Clone, Debug)]
pub struct MockOptions {
    /// The slaves in wiring order: a number of ravs drives (`6`), or profiles by name
    /// (`coupler,dio8,drive-b,drive-b,drive,drive,drive,drive`): drive, drive-b, drive-fixed,
    /// drive-minimal, coupler, dio8, or the type of a device of an `--esi` file.
    #[arg(long, default_value = "6")]
    pub slaves: String,
    /// ESI files (ETG.2000) whose CiA 402 devices `--slaves` may name by their type: the mock
    /// reports their identity, name and default PDOs.
    #[arg(long)]
    pub esi: Vec<PathBuf>,
    /// Initial positions, counts, comma-separated (one per drive, in their order; missing
    /// ones are 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub positions: Vec<i32>,
    /// Position lag time constant, ms.
    #[arg(long, default_value_t = 2.0)]
    pub lag_ms: f64,
    /// Following error window, counts.
    #[arg(long, default_value_t = 200_000)]
    pub following_window: u32,
    /// This slave (from 1) reports a wrong product code.
    #[arg(long)]
    pub wrong_identity: Option<usize>,
    /// Fraction of frames to drop.
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    /// Fraction of frames to delay.
    #[arg(long, default_value_t = 0.0)]
    pub delay_fraction: f64,
    /// Delay of those frames, µs.
    #[arg(long, default_value_t = 0)]
    pub delay_us: u64,
    /// Seed for choosing which frames to drop or delay.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Spin on the socket (fast answers, one busy core) instead of sleeping in it.
    #[arg(long)]
    pub busy_poll: bool,
    /// Leave unanswered a frame that waited longer than this for the mock, µs (0: answer
    /// all). The default is the longest SOEM waits for one reply (EC_TIMEOUTRET).
    #[arg(long, default_value_t = 2000)]
    pub max_queued_us: u64,
    /// SCHED_FIFO priority of the frame loop (0, the default: the normal scheduler), so that
    /// a loaded machine does not delay the answers as a hardware ESC never would.
    #[arg(long)]
    pub priority: Option<u8>,
    /// CPUs for the frame loop (comma-separated; default: any), away from the master's.
    #[arg(long, value_delimiter = ',')]
    pub cpus: Vec<usize>,
}

impl MockOptions {
    /// The options as the command line defaults them.
    pub fn defaults() -> Self {
        #[derive(clap::Parser)]
        struct Defaults {
            #[command(flatten)]
            o: MockOptions,
        }
        <Defaults as clap::Parser>::parse_from(["ravs-mock-slave"]).o
    }

    /// Checks the options; the message names the option and its range.
    pub fn check(&self) -> Result<(), String> {
        let n = self.profiles()?.len();
        if n == 0 || n > 64 {
            return Err(format!("--slaves {}: {n} slaves, out of range 1..=64", self.slaves));
        }
        if !(0.0..=1.0).contains(&self.drop) || !(0.0..=1.0).contains(&self.delay_fraction) {
            return Err("--drop and --delay-fraction must be in 0..=1".into());
        }
        if !(self.lag_ms > 0.0 && self.lag_ms.is_finite()) {
            return Err(format!("--lag-ms {} must be positive", self.lag_ms));
        }
        if self.wrong_identity.is_some_and(|k| k == 0 || k > n) {
            return Err(format!("--wrong-identity must be 1..={n}"));
        }
        Ok(())
    }

    /// The slaves `--slaves` names.
    pub fn profiles(&self) -> Result<Vec<Spec>, String> {
        let files = self
            .esi
            .iter()
            .map(|p| esi::load(p).map_err(|e| format!("--esi {}: {e}", p.display())))
            .collect::<Result<Vec<_>, _>>()?;
        parse_chain(&self.slaves, &files).map_err(|e| format!("--slaves {}: {e}", self.slaves))
    }

    /// The configuration of a mock on `interface` with control socket `control` (the
    /// options passed [`Self::check`]).
    pub fn config(&self, interface: String, control: Option<PathBuf>) -> MockConfig {
        MockConfig {
            interface,
            slaves: self.profiles().unwrap_or_default(),
            wrong_identity: self.wrong_identity,
            positions: self.positions.clone(),
            lag_s: self.lag_ms * 1e-3,
            following_window: self.following_window,
            drop: self.drop,
            delay: (self.delay_fraction, self.delay_us),
            seed: self.seed,
            control,
            busy_poll: self.busy_poll,
            max_queued: std::time::Duration::from_micros(self.max_queued_us),
        }
    }

    /// The same options as command-line arguments, to start the mock process with.
    pub fn to_args(&self) -> Vec<String> {
        let list = |v: &[String]| v.join(",");
        let mut a = vec![
            format!("--slaves={}", self.slaves),
            format!("--lag-ms={}", self.lag_ms),
            format!("--following-window={}", self.following_window),
            format!("--drop={}", self.drop),
            format!("--delay-fraction={}", self.delay_fraction),
            format!("--delay-us={}", self.delay_us),
            format!("--seed={}", self.seed),
            format!("--max-queued-us={}", self.max_queued_us),
        ];
        if let Some(p) = self.priority {
            a.push(format!("--priority={p}"));
        }
        // Absolute: the mock may start in another directory.
        a.extend(
            self.esi
                .iter()
                .map(|p| format!("--esi={}", std::path::absolute(p).unwrap_or_else(|_| p.clone()).display())),
        );
        if !self.positions.is_empty() {
            a.push(format!("--positions={}", list(&self.positions.iter().map(|p| p.to_string()).collect::<Vec<_>>())));
        }
        if !self.cpus.is_empty() {
            a.push(format!("--cpus={}", list(&self.cpus.iter().map(|c| c.to_string()).collect::<Vec<_>>())));
        }
        if let Some(k) = self.wrong_identity {
            a.push(format!("--wrong-identity={k}"));
        }
        if self.busy_poll {
            a.push("--busy-poll".into());
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        o: MockOptions,
    }

    #[test]
    fn options_survive_the_trip_through_arguments() {
        let o = Cli::parse_from([
            "x",
            "--slaves",
            "coupler,drive-b,drive,drive",
            "--positions",
            "-5,7",
            "--drop",
            "0.01",
            "--wrong-identity",
            "2",
            "--busy-poll",
            "--cpus",
            "0,1",
            "--priority",
            "70",
        ])
        .o;
        assert!(o.check().is_ok());
        let back = Cli::parse_from(std::iter::once("x".to_string()).chain(o.to_args())).o;
        assert_eq!(back.to_args(), o.to_args());
        assert_eq!(back.profiles().unwrap().len(), 4);
        assert_eq!(
            (back.positions, back.cpus, back.wrong_identity, back.drop),
            (vec![-5, 7], vec![0, 1], Some(2), 0.01)
        );
        assert!(Cli::parse_from(["x", "--slaves", "0"]).o.check().unwrap_err().contains("1..=64"));
        assert!(Cli::parse_from(["x", "--slaves", "drive,servo"]).o.check().unwrap_err().contains("\"servo\""));
        assert_eq!((MockOptions::defaults().profiles().unwrap().len(), MockOptions::defaults().lag_ms), (6, 2.0));
    }
}

//! Fault injection: what the mock's command line and control socket can do to the bus.
//! One command per line: `drop F`, `delay F US`, `unplug N`, `plug N`, `fault N CODE`,
//! `safeop N CODE`, `input N BITS`, `status` (slaves count from 1, codes in hex or decimal).

use thiserror::Error;

/// A fault-injection command.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Drop this fraction of frames (0..=1).
    Drop(f64),
    /// Delay this fraction of frames by this many µs.
    Delay(f64, u64),
    /// Let the next M frames through, then lose the N after them: `lose N after M`.
    Lose {
        /// Frames to lose.
        count: u64,
        /// Frames to let through first.
        after: u64,
    },
    /// Stop reading frames for this many ms, as a stalled host would: they queue meanwhile.
    Stall(u64),
    /// Pull the cable in front of slave N: it and every slave after it stop answering.
    Unplug(usize),
    /// Plug slave N (and those after it) back; they come back power-cycled, in INIT.
    Plug(usize),
    /// Put drive N in fault with this error code (0x603F).
    DriveFault(usize, u16),
    /// Slave N falls back to SAFE-OP with this AL status code.
    SafeOp(usize, u16),
    /// Set the input bits of I/O terminal N (what its wires carry).
    Input(usize, u8),
    /// Report the chain's state.
    Status,
}

/// A command that could not be read.
#[derive(Debug, Error, PartialEq)]
#[error(
    "bad fault command {line:?}: {why} (expected drop F | delay F US | lose N after M | stall MS | unplug N | plug N | fault N CODE | safeop N CODE | input N BITS | status)"
)]
pub struct CommandError {
    /// The line.
    pub line: String,
    /// What was wrong.
    pub why: String,
}

fn number(s: &str) -> Option<u64> {
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

impl Command {
    /// Parses one line; slave numbers are checked against `slaves`.
    pub fn parse(line: &str, slaves: usize) -> Result<Self, CommandError> {
        let err = |why: &str| CommandError { line: line.to_string(), why: why.to_string() };
        let w: Vec<&str> = line.split_whitespace().collect();
        let fraction = |s: &str| {
            s.parse::<f64>().ok().filter(|f| (0.0..=1.0).contains(f)).ok_or_else(|| err("fraction must be in 0..=1"))
        };
        let slave = |s: &str| {
            number(s)
                .map(|n| n as usize)
                .filter(|n| (1..=slaves).contains(n))
                .ok_or_else(|| err(&format!("slave must be 1..={slaves}")))
        };
        let code = |s: &str| {
            number(s).filter(|c| *c <= 0xFFFF).map(|c| c as u16).ok_or_else(|| err("code must be a 16-bit number"))
        };
        match w.as_slice() {
            ["drop", f] => Ok(Command::Drop(fraction(f)?)),
            ["delay", f, us] => Ok(Command::Delay(
                fraction(f)?,
                number(us).filter(|u| *u <= 1_000_000).ok_or_else(|| err("delay must be 0..=1000000 µs"))?,
            )),
            ["lose", n, "after", m] => match (number(n), number(m)) {
                (Some(count), Some(after)) => Ok(Command::Lose { count, after }),
                _ => Err(err("frame counts must be whole numbers")),
            },
            ["stall", ms] => Ok(Command::Stall(
                number(ms).filter(|m| *m <= 10_000).ok_or_else(|| err("stall must be 0..=10000 ms"))?,
            )),
            ["unplug", n] => Ok(Command::Unplug(slave(n)?)),
            ["plug", n] => Ok(Command::Plug(slave(n)?)),
            ["fault", n, c] => Ok(Command::DriveFault(slave(n)?, code(c)?)),
            ["safeop", n, c] => Ok(Command::SafeOp(slave(n)?, code(c)?)),
            ["input", n, b] => Ok(Command::Input(
                slave(n)?,
                number(b).filter(|b| *b <= 0xFF).ok_or_else(|| err("input bits must be an 8-bit number"))? as u8,
            )),
            ["status"] => Ok(Command::Status),
            [] => Err(err("empty")),
            _ => Err(err("unknown command or wrong number of arguments")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_refuses_precisely() {
        assert_eq!(Command::parse("drop 0.01", 6), Ok(Command::Drop(0.01)));
        assert_eq!(Command::parse("delay 0.5 300", 6), Ok(Command::Delay(0.5, 300)));
        assert_eq!(Command::parse(" fault 2 0x7305 ", 6), Ok(Command::DriveFault(2, 0x7305)));
        assert_eq!(Command::parse("safeop 6 27", 6), Ok(Command::SafeOp(6, 27)));
        assert_eq!(Command::parse("lose 1 after 2", 6), Ok(Command::Lose { count: 1, after: 2 }));
        assert!(Command::parse("lose one after 2", 6).unwrap_err().why.contains("whole numbers"));
        assert_eq!(Command::parse("stall 30", 6), Ok(Command::Stall(30)));
        assert!(Command::parse("stall 20000", 6).unwrap_err().why.contains("0..=10000"));
        assert!(Command::parse("unplug 7", 6).unwrap_err().why.contains("1..=6"));
        assert!(Command::parse("drop 2", 6).unwrap_err().why.contains("fraction"));
        assert!(Command::parse("fault 1 0x10000", 6).unwrap_err().why.contains("16-bit"));
        assert!(Command::parse("explode", 6).is_err());
        assert_eq!(Command::parse("input 2 0x81", 6), Ok(Command::Input(2, 0x81)));
        assert!(Command::parse("input 2 256", 6).unwrap_err().why.contains("8-bit"));
    }
}

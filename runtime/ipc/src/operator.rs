//! The operator's end of the command service: send a command to the running cell's control
//! and wait for its result, as `ravs cmd`, `ravs run --start` and the tests do.

use crate::error::{IpcError, iox};
use crate::services::{LatestSubscriber, Services, Svc};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use shm_schemas::{CommandKind, CommandResult, OperatorCommand, RobotState};
use std::time::{Duration, Instant};

/// A sender of operator commands that waits for their results.
pub struct Operator {
    commands: Publisher<Svc, OperatorCommand, ()>,
    results: Subscriber<Svc, CommandResult, ()>,
    state: LatestSubscriber<RobotState>,
    next: u64,
    /// The command service's name, for messages.
    service: String,
}

/// Why a command got no result.
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    /// Shared memory failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Control did not answer in time.
    #[error(
        "no answer from control within {0:?} on {1}: is the cell running (`ravs run`, or ravs.target under systemd)?"
    )]
    NoAnswer(Duration, String),
}

impl Operator {
    /// An operator of the cell `services` belong to.
    pub fn new(services: &Services) -> Result<Self, IpcError> {
        let commands = services.command_publisher()?;
        let results = services
            .command_results()?
            .subscriber_builder()
            .create()
            .map_err(|e| iox("command result subscriber")(&e))?;
        let state = services.state_subscriber()?;
        // Sequences unique to this sender: its process id in the high bits, a count in the low.
        let next = (u64::from(std::process::id()) << 32) | (crate::clock::now_ns() & 0xFFFF_0000);
        Ok(Self { commands, results, state, next, service: services.names().commands.clone() })
    }

    /// A command of `kind` with no payload and this sender's next sequence.
    pub fn command(&mut self, kind: CommandKind) -> OperatorCommand {
        self.next += 1;
        OperatorCommand::new(kind, self.next)
    }

    /// Sends `c` and waits up to `timeout` for its result (results of other senders' commands
    /// are passed over).
    pub fn send(&mut self, c: OperatorCommand, timeout: Duration) -> Result<CommandResult, OperatorError> {
        self.commands.send_copy(c).map_err(|e| iox("command send")(&e))?;
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(r) = self.results.receive().map_err(|e| iox("command result receive")(&e))? {
                if r.sequence == c.sequence {
                    return Ok(*r.payload());
                }
            }
            if Instant::now() >= deadline {
                return Err(OperatorError::NoAnswer(timeout, self.service.clone()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The newest robot state, waiting up to `timeout` for one.
    pub fn state(&self, timeout: Duration) -> Result<Option<RobotState>, IpcError> {
        let deadline = Instant::now() + timeout;
        let mut skipped = 0;
        loop {
            if let Some(s) = crate::services::newest(&self.state, &mut skipped)? {
                return Ok(Some(s));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

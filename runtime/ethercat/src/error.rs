//! What can go wrong on the bus, said so that a person can act on it: which slave, what was
//! found, what was expected.

use thiserror::Error;

/// The first mapping write a drive refused: object, subindex, abort code.
pub type Refusal = (u16, u8, u32);

/// A bus error.
#[derive(Debug, Error)]
pub enum BusError {
    /// The interface could not be opened.
    #[error("cannot open EtherCAT interface {interface:?}: {why}")]
    Open {
        /// The network interface.
        interface: String,
        /// Why it failed.
        why: String,
    },
    /// No slave answered.
    #[error("no EtherCAT slave answers on {interface:?} (cable, power, or the mock bus not up: `ravs bus up`)")]
    NoSlaves {
        /// The network interface.
        interface: String,
    },
    /// Another number of slaves than the cell has.
    #[error("found {found} slaves on the bus, the cell configures {expected}")]
    SlaveCount {
        /// The value found.
        found: usize,
        /// What was expected.
        expected: usize,
    },
    /// A slave is not the device the cell configures.
    #[error("slave {position} ({name}): {field} is {found:#010x}, the cell expects {expected:#010x}")]
    Identity {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Its name (from its SII).
        name: String,
        /// Which identity field.
        field: &'static str,
        /// The value found.
        found: u32,
        /// What was expected.
        expected: u32,
    },
    /// A state transition did not complete.
    #[error("slave {position} ({name}) did not reach {target}: it is in {state}{}", al_code_text(*.code))]
    State {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Its name (from its SII).
        name: String,
        /// The state asked for.
        target: &'static str,
        /// The state it is in.
        state: String,
        /// AL status code.
        code: u16,
    },
    /// The process data SOEM sized differs from the mapping the drive reported.
    #[error(
        "slave {position} ({name}): SOEM maps {outputs} output and {inputs} input bytes, the mapping it reports holds {want_outputs} and {want_inputs}"
    )]
    Mapping {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Its name (from its SII).
        name: String,
        /// Output bytes SOEM mapped.
        outputs: usize,
        /// Input bytes SOEM mapped.
        inputs: usize,
        /// Output bytes of the reported mapping.
        want_outputs: usize,
        /// Input bytes of the reported mapping.
        want_inputs: usize,
    },
    /// A drive's mapping cannot run it.
    #[error("slave {position} ({name}): {error}{}", refused_text(.refused))]
    Layout {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Its name (from its SII).
        name: String,
        /// Why the mapping cannot run the drive.
        error: cia402::mapping::LayoutError,
        /// The mapping write the drive refused, if any.
        refused: Option<Refusal>,
    },
    /// A required object is not in the drive's object dictionary.
    #[error(
        "slave {position}: object {object} is required but the drive does not have it (abort code {abort:#010x}: {})",
        ecat::abort::text(*.abort)
    )]
    NoObject {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// The object.
        object: cia402::mapping::Entry,
        /// SDO abort code.
        abort: u32,
    },
    /// A start-up SDO did not read back as written.
    #[error("slave {position}: start-up SDO {index:#06x}:{sub:02x} was written as {wrote:#x} but reads back {read:#x}")]
    Startup {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// The value written.
        wrote: u32,
        /// The value read back.
        read: u32,
    },
    /// An SDO transfer failed.
    #[error("slave {position}: SDO {what} {index:#06x}:{sub:02x} failed{}", abort_text(*.abort))]
    Sdo {
        /// Position of the slave on the bus, from 1.
        position: usize,
        /// Upload or download.
        what: &'static str,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// SDO abort code.
        abort: Option<u32>,
    },
    /// Distributed clocks could not be configured.
    #[error("no slave on the bus supports distributed clocks; the drives need SYNC0")]
    NoDc,
    /// Errors SOEM collected in its error list.
    #[error("SOEM reported: {0}")]
    Soem(String),
    /// A configuration value cannot be used.
    #[error("bus configuration: {0}")]
    Config(String),
}

fn al_code_text(code: u16) -> String {
    if code == 0 { String::new() } else { format!(", AL status code {code:#06x} ({})", al_status_text(code)) }
}

fn abort_text(abort: Option<u32>) -> String {
    match abort {
        Some(a) => format!(": abort code {a:#010x} ({})", ecat::abort::text(a)),
        None => ": no answer".into(),
    }
}

fn refused_text(refused: &Option<Refusal>) -> String {
    match refused {
        Some((index, sub, code)) => format!(
            "; the mapping read back is the drive's own: it refused ravs's write of {index:#06x}:{sub:02x} with abort code {code:#010x} ({})",
            ecat::abort::text(*code)
        ),
        None => String::new(),
    }
}

/// The meaning of an AL status code (ETG.1000.6 table 11).
pub use ecat::status::text as al_status_text;

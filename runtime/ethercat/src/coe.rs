//! A drive's PDO mapping over CoE, the standard way (CiA 301 / ETG.1020): in PRE-OP the
//! assignment's count to 0, each PDO's count to 0, its entries, its count, the assignment's
//! entries, its count; then the mapping read back as the drive reports it, which is what the
//! process-data layout is built from. A drive that refuses a write (a fixed mapping) keeps
//! its own, and that is used when it holds what the cycle needs.

use crate::error::{BusError, Refusal};
use crate::master::Master;
use cia402::mapping::{Entry, Mapping, Pdo};
use cia402::objects::{SM2_ASSIGN, SM3_ASSIGN};
use ecat::abort;

/// What configuring a drive's mapping did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Configured {
    /// The mapping as the drive reports it afterwards.
    pub reported: Mapping,
    /// The first write the drive refused (its mapping or assignment is fixed), if any.
    pub refused: Option<Refusal>,
    /// Optional objects left out because the drive does not have them.
    pub absent: Vec<Entry>,
}

/// Whether an abort says the object is not there (as opposed to the drive refusing access).
fn absent(abort_code: u32) -> bool {
    matches!(abort_code, abort::NO_OBJECT | abort::NO_SUBINDEX)
}

/// Writes one SM's assignment and PDOs; returns the first refusal (the rest of the SM is then
/// left as the drive has it).
fn write_sm(m: &mut Master, position: usize, assign: u16, pdos: &[Pdo]) -> Result<Option<Refusal>, BusError> {
    let mut w = |index: u16, sub: u8, bytes: &[u8]| -> Result<Option<Refusal>, BusError> {
        match m.sdo_write(position, index, sub, bytes) {
            Ok(()) => Ok(None),
            Err(BusError::Sdo { abort: Some(code), .. }) => Ok(Some((index, sub, code))),
            Err(e) => Err(e),
        }
    };
    macro_rules! step {
        ($e:expr) => {
            if let Some(r) = $e? {
                return Ok(Some(r));
            }
        };
    }
    step!(w(assign, 0, &[0]));
    for pdo in pdos {
        step!(w(pdo.index, 0, &[0]));
        for (k, e) in pdo.entries.iter().enumerate() {
            step!(w(pdo.index, k as u8 + 1, &e.raw().to_le_bytes()));
        }
        step!(w(pdo.index, 0, &[pdo.entries.len() as u8]));
    }
    for (k, pdo) in pdos.iter().enumerate() {
        step!(w(assign, k as u8 + 1, &pdo.index.to_le_bytes()));
    }
    step!(w(assign, 0, &[pdos.len() as u8]));
    Ok(None)
}

/// Configures drive `position` for `want` in PRE-OP and reads the result back. Objects of
/// `want` that the drive does not have are left out first when optional; a required one
/// (`required`) it does not have is refused here, naming it.
pub fn configure(m: &mut Master, position: usize, want: &Mapping, required: &[u16]) -> Result<Configured, BusError> {
    let mut gone = Vec::new();
    let mut keep = |pdos: &[Pdo], m: &mut Master| -> Result<Vec<Pdo>, BusError> {
        let mut out = Vec::new();
        for pdo in pdos {
            let mut entries = Vec::new();
            for e in &pdo.entries {
                // Index 0 is a gap: nothing to ask for.
                let probe = if e.index == 0 { Ok(0) } else { m.sdo_read(position, e.index, e.sub) };
                if let Err(BusError::Sdo { abort: Some(abort), .. }) = probe
                    && absent(abort)
                {
                    if required.contains(&e.index) {
                        return Err(BusError::NoObject { position, object: *e, abort });
                    }
                    gone.push(*e);
                    continue;
                }
                entries.push(*e);
            }
            out.push(Pdo { index: pdo.index, entries });
        }
        Ok(out)
    };
    let rx = keep(&want.rx, m)?;
    let tx = keep(&want.tx, m)?;
    let refused = match write_sm(m, position, SM2_ASSIGN, &rx)? {
        Some(r) => Some(r),
        None => write_sm(m, position, SM3_ASSIGN, &tx)?,
    };
    Ok(Configured { reported: read(m, position)?, refused, absent: gone })
}

/// The mapping drive `position` reports: its assignments and every assigned PDO's entries.
pub fn read(m: &mut Master, position: usize) -> Result<Mapping, BusError> {
    let mut sm = |assign: u16| -> Result<Vec<Pdo>, BusError> {
        let n = m.sdo_read(position, assign, 0)? as u8;
        let mut pdos = Vec::new();
        for k in 1..=n {
            let index = m.sdo_read(position, assign, k)? as u16;
            let count = m.sdo_read(position, index, 0)? as u8;
            let entries =
                (1..=count).map(|j| m.sdo_read(position, index, j).map(Entry::from_raw)).collect::<Result<_, _>>()?;
            pdos.push(Pdo { index, entries });
        }
        Ok(pdos)
    };
    Ok(Mapping { rx: sm(SM2_ASSIGN)?, tx: sm(SM3_ASSIGN)? })
}

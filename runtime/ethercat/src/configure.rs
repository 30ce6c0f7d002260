//! Configuring a scanned bus for the cell's chain, in PRE-OP: each drive's start-up SDOs
//! (each read back), its PDO mapping written and read back ([`crate::coe`]), its layout from
//! what it reports, the mode over SDO where the mapping lacks it; then the process image,
//! distributed clocks and SAFE-OP ([`Master::map_and_safe_op`]).

use crate::error::BusError;
use crate::master::{AlState, Master};
use crate::plan::ChainPlan;
use cia402::mapping::Layout;
use cia402::objects::MODES_OF_OPERATION;

/// PRE-OP; for each drive of `plan` its start-up SDOs, its PDO mapping written and read
/// back (see [`crate::coe`]) and its layout; the process image; distributed clocks with
/// SYNC0 at `cycle_ns` on the drives; SAFE-OP. Returns what is worth telling about the
/// configuration (fixed mappings kept, optional objects left out).
pub fn configure(m: &mut Master, cycle_ns: u32, plan: &ChainPlan) -> Result<Vec<String>, BusError> {
    m.request_state(AlState::PreOp, 2_000_000)?;
    let n = m.slave_count();
    let mut layouts = vec![None; n + 1];
    let mut notes = Vec::new();
    let required = Layout::required(plan.mode);
    for (i, slot) in layouts.iter_mut().enumerate().skip(1) {
        let Some(d) = plan.at(i).and_then(|p| p.drive.as_ref()) else { continue };
        let name = m.slave(i).name;
        // SOEM reads the mapping with complete access wherever the SII claims it; many drives
        // claim more than they do well, so it is the cell's choice.
        if !m.allow_complete_access(i, d.complete_access) && d.complete_access {
            notes.push(format!(
                "slave {i} ({name}): complete access asked for, but its SII does not offer it: not used"
            ));
        }
        for s in &d.startup {
            m.sdo_write(i, s.index, s.sub, &s.bytes)?;
            m.check_back(i, s.index, s.sub, &s.bytes)?;
            tracing::info!(slave = i, "start-up SDO {:#06x}:{:02x} = {:02x?}, read back", s.index, s.sub, s.bytes);
        }
        let c = crate::coe::configure(m, i, &d.mapping, &required)?;
        let layout = Layout::new(&c.reported, plan.mode).map_err(|error| BusError::Layout {
            position: i,
            name: name.clone(),
            error,
            refused: c.refused,
        })?;
        if let Some((index, sub, code)) = c.refused {
            notes.push(format!(
                "slave {i} ({name}): keeps its own mapping ({} output, {} input bytes): it refused {index:#06x}:{sub:02x} with {code:#010x} ({})",
                layout.rx.bytes,
                layout.tx.bytes,
                ecat::abort::text(code)
            ));
        }
        for e in &c.absent {
            notes.push(format!(
                "slave {i} ({name}): has no {}, left out of its mapping",
                cia402::objects::describe(e.index)
            ));
        }
        if layout.rx.mode.is_none() {
            // The mode is not in its outputs: set it once.
            let mode = [plan.mode as u8];
            m.sdo_write(i, MODES_OF_OPERATION, 0, &mode)?;
            m.check_back(i, MODES_OF_OPERATION, 0, &mode)?;
        }
        *slot = Some(layout);
    }
    for note in &notes {
        tracing::info!("{note}");
    }
    m.set_layouts(layouts);
    m.map_and_safe_op(cycle_ns)?;
    Ok(notes)
}

//! The chain the cell file describes, checked against the bus: which slave sits at which
//! position, what it must report itself to be, and for each drive the joint it moves, the PDO
//! mapping ravs writes and the start-up SDOs.

use crate::error::BusError;
use crate::master::SlaveInfo;
use cia402::mapping::{Entry, Mapping, Pdo};
use cia402::objects;
use rt_config::{CellConfig, DriveModel, ObjectEntry, SlaveConfig, SlaveRole};

/// Joints of the arm, each moved by one drive.
pub const AXES: usize = 6;

/// What a slave must report itself to be (a field not given is not checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Identity {
    /// Vendor ID.
    pub vendor: Option<u32>,
    /// Product code.
    pub product: Option<u32>,
    /// Revision.
    pub revision: Option<u32>,
}

/// One SDO written in PRE-OP, then read back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Startup {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub sub: u8,
    /// The value, little-endian, as long as its type.
    pub bytes: Vec<u8>,
}

/// How one drive is configured.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DrivePlan {
    /// The joint it moves, from 0.
    pub joint: usize,
    /// The mapping written (the drive may keep its own when it refuses, see [`crate::coe`]).
    pub mapping: Mapping,
    /// Start-up SDOs, in order.
    pub startup: Vec<Startup>,
    /// Complete access allowed.
    pub complete_access: bool,
}

/// A named input or output of an I/O terminal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Signal {
    /// Its name in the cell file.
    pub name: String,
    /// The terminal's position, from 1.
    pub position: usize,
    /// Its channel on the terminal, from 1 (bit channel - 1 of its inputs or outputs).
    pub channel: u8,
    /// An output (else an input).
    pub output: bool,
}

/// One position of the chain.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlavePlan {
    /// Position from 1.
    pub position: usize,
    /// Its name in messages.
    pub name: String,
    /// What it must report.
    pub identity: Identity,
    /// For a drive: how it is configured.
    pub drive: Option<DrivePlan>,
}

/// The whole chain, and the mode the drives run in.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChainPlan {
    /// Every slave, by position.
    pub slaves: Vec<SlavePlan>,
    /// The I/O terminals' named signals.
    pub signals: Vec<Signal>,
    /// Mode of operation ([`cia402::mode::CSP`] or [`cia402::mode::CSV`]).
    pub mode: i8,
}

/// The entry an object of the cell file stands for; an object ravs does not know needs its
/// bit length.
fn entry(key: &str, o: &ObjectEntry) -> Result<Entry, BusError> {
    let bits = match (o.bits, o.sub) {
        (Some(b), _) => b,
        (None, 0) => objects::bits(o.index).ok_or_else(|| {
            BusError::Config(format!(
                "{key}: object {:#06x} is not a CiA 402 object ravs knows: give its subindex and bit length, e.g. \"{:#06x}:00/16\"",
                o.index, o.index
            ))
        })?,
        (None, _) => {
            return Err(BusError::Config(format!(
                "{key}: object {:#06x}:{:02x} needs its bit length, e.g. \"{:#06x}:{:02x}/16\"",
                o.index, o.sub, o.index, o.sub
            )));
        }
    };
    if let Some(known) = objects::bits(o.index).filter(|k| o.sub == 0 && *k != bits) {
        return Err(BusError::Config(format!("{key}: {} has {known} bits, not {bits}", objects::describe(o.index))));
    }
    Ok(Entry::new(o.index, o.sub, bits))
}

/// The device of a model's ESI file, if it names one.
fn esi_device(key: &str, m: &DriveModel) -> Result<Option<(u32, esi::Device)>, BusError> {
    let (Some(path), Some(name)) = (&m.esi, &m.esi_device) else { return Ok(None) };
    let file = esi::load(path).map_err(|e| BusError::Config(format!("{key}.esi: {e}")))?;
    let d = file.device(name).ok_or_else(|| {
        let names: Vec<_> = file.devices.iter().map(|d| format!("{:?} ({:#010x})", d.type_name, d.product)).collect();
        BusError::Config(format!(
            "{key}.esi_device: {name:?} is not in {}: it holds {}",
            path.display(),
            names.join(", ")
        ))
    })?;
    if !d.has_sync0() {
        return Err(BusError::Config(format!(
            "{key}.esi_device: {name:?} has no DC mode that activates SYNC0 in {}: a CSP/CSV drive here needs one",
            path.display()
        )));
    }
    Ok(Some((file.vendor, d.clone())))
}

/// The PDOs an ESI device assigns by default.
fn esi_pdos(pdos: &[esi::Pdo]) -> Vec<Pdo> {
    esi::Device::default_pdos(pdos)
        .map(|p| Pdo {
            index: p.index,
            entries: p.entries.iter().map(|e| Entry::new(e.index, e.sub, e.bits)).collect(),
        })
        .collect()
}

/// The drive configuration a model gives joint `joint`; `key` names the model in messages.
/// What the model leaves out comes from its ESI device, else the standard mapping.
fn drive_plan(key: &str, m: &DriveModel, joint: usize) -> Result<(DrivePlan, Identity), BusError> {
    let from_esi = esi_device(key, m)?;
    let defaults = match &from_esi {
        Some((_, d)) => Mapping { rx: esi_pdos(&d.rx), tx: esi_pdos(&d.tx) },
        None => Mapping::standard(),
    };
    let side = |field: &str, index: Option<u16>, list: &[ObjectEntry], default: &[Pdo]| -> Result<Vec<Pdo>, BusError> {
        if list.is_empty() {
            let mut d = default.to_vec();
            if let (Some(i), Some(first)) = (index, d.first_mut()) {
                first.index = i;
            }
            return Ok(d);
        }
        let entries =
            list.iter().enumerate().map(|(k, o)| entry(&format!("{key}.{field}[{k}]"), o)).collect::<Result<_, _>>()?;
        let base = if field == "rx" { cia402::objects::RXPDO } else { cia402::objects::TXPDO };
        Ok(vec![Pdo { index: index.or(default.first().map(|p| p.index)).unwrap_or(base), entries }])
    };
    let mapping =
        Mapping { rx: side("rx", m.rx_pdo, &m.rx, &defaults.rx)?, tx: side("tx", m.tx_pdo, &m.tx, &defaults.tx)? };
    let identity = Identity {
        vendor: m.vendor.or(from_esi.as_ref().map(|(v, _)| *v)),
        product: m.product.or(from_esi.as_ref().map(|(_, d)| d.product)),
        revision: m.revision.or(from_esi.as_ref().map(|(_, d)| d.revision)),
    };
    let esi_ca = from_esi.as_ref().is_none_or(|(_, d)| d.coe.is_some_and(|c| c.complete_access));
    let startup = m
        .startup
        .iter()
        .map(|s| Startup {
            index: s.object.index,
            sub: s.object.sub,
            bytes: (s.value as u32).to_le_bytes()[..s.kind.bytes()].to_vec(),
        })
        .collect();
    Ok((DrivePlan { joint, mapping, startup, complete_access: m.complete_access && esi_ca }, identity))
}

impl ChainPlan {
    /// The chain of `cell`: its `bus.slaves`, or six drives of `[bus]`'s identity, joint n at
    /// position n.
    pub fn from_cell(cell: &CellConfig) -> Result<Self, BusError> {
        let b = &cell.bus;
        let mode = match b.mode {
            rt_config::BusMode::Csp => cia402::mode::CSP,
            rt_config::BusMode::Csv => cia402::mode::CSV,
        };
        let default: Vec<SlaveConfig> = (1..=AXES as u8)
            .map(|j| SlaveConfig { role: SlaveRole::Drive, joint: Some(j), ..Default::default() })
            .collect();
        let list = if b.slaves.is_empty() { &default } else { &b.slaves };
        let mut slaves = Vec::new();
        let mut signals = Vec::new();
        let mut models: Vec<(Option<String>, DrivePlan, Identity)> = Vec::new();
        for (i, s) in list.iter().enumerate() {
            let position = i + 1;
            for (dir, output) in [(&s.inputs, false), (&s.outputs, true)] {
                signals.extend(dir.iter().map(|(name, &channel)| Signal {
                    name: name.clone(),
                    position,
                    channel,
                    output,
                }));
            }
            let name = s.name.clone().unwrap_or_else(|| match s.joint {
                Some(j) => format!("joint {j} drive"),
                None => format!("{} at {position}", s.role),
            });
            let (identity, drive) = match s.role {
                SlaveRole::Drive => {
                    let joint = s.joint.map(|j| j as usize - 1).ok_or_else(|| {
                        BusError::Config(format!("bus.slaves[{i}]: a drive needs the joint it moves"))
                    })?;
                    // Each model once (its ESI file read once), whatever the drives using it.
                    let (mut drive, model_id) = match models.iter().find(|(name, ..)| *name == s.model) {
                        Some((_, d, id)) => (d.clone(), *id),
                        None => {
                            let key = s.model.as_ref().map_or("bus".to_string(), |n| format!("bus.models.{n}"));
                            let (d, id) = drive_plan(&key, &b.model_of(s), joint)?;
                            models.push((s.model.clone(), d.clone(), id));
                            (d, id)
                        }
                    };
                    drive.joint = joint;
                    let id = Identity {
                        vendor: s.vendor.or(model_id.vendor),
                        product: s.product.or(model_id.product),
                        revision: s.revision.or(model_id.revision),
                    };
                    (id, Some(drive))
                }
                SlaveRole::Coupler | SlaveRole::Io => {
                    (Identity { vendor: s.vendor, product: s.product, revision: s.revision }, None)
                }
            };
            slaves.push(SlavePlan { position, name, identity, drive });
        }
        let plan = Self { slaves, signals, mode };
        plan.drive_positions()?;
        Ok(plan)
    }

    /// The position of the drive of each joint.
    pub fn drive_positions(&self) -> Result<[usize; AXES], BusError> {
        let mut p = [0usize; AXES];
        for s in &self.slaves {
            if let Some(d) = &s.drive {
                p[d.joint] = s.position;
            }
        }
        match p.iter().position(|x| *x == 0) {
            Some(j) => Err(BusError::Config(format!("no drive on the bus moves joint {}", j + 1))),
            None => Ok(p),
        }
    }

    /// The plan of the slave at `position`.
    pub fn at(&self, position: usize) -> Option<&SlavePlan> {
        self.slaves.get(position.wrapping_sub(1))
    }

    /// Refuses a bus that does not hold the planned slaves, position by position.
    pub fn check(&self, found: &[SlaveInfo]) -> Result<(), BusError> {
        for s in found {
            let Some(p) = self.at(s.position) else { break };
            for (field, have, want) in [
                ("vendor ID", s.vendor, p.identity.vendor),
                ("product code", s.product, p.identity.product),
                ("revision", s.revision, p.identity.revision),
            ] {
                if let Some(want) = want.filter(|w| *w != have) {
                    return Err(BusError::Identity {
                        position: s.position,
                        name: format!("{}, planned as {}", s.name, p.name),
                        field,
                        found: have,
                        expected: want,
                    });
                }
            }
        }
        if found.len() != self.slaves.len() {
            return Err(BusError::SlaveCount { found: found.len(), expected: self.slaves.len() });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The demo cell with `extra` appended (tables under `bus`).
    fn cell(extra: &str) -> Result<CellConfig, rt_config::ConfigError> {
        rt_config::parse(&format!("{}\n{extra}", rt_config::DEMO), "cell.toml")
    }

    #[test]
    fn the_default_chain_is_six_drives_in_joint_order() {
        let plan = ChainPlan::from_cell(&cell("").unwrap()).unwrap();
        assert_eq!(plan.drive_positions().unwrap(), [1, 2, 3, 4, 5, 6]);
        assert_eq!(plan.slaves[0].drive.as_ref().unwrap().mapping, Mapping::standard());
        assert_eq!(plan.slaves[0].identity.vendor, Some(0x0A55));
    }

    #[test]
    fn a_mixed_chain_maps_joints_to_positions() {
        let mut extra =
            String::from("[[bus.slaves]]\nrole = \"coupler\"\n[[bus.slaves]]\nrole = \"io\"\nproduct = 0x808\n");
        extra += "inputs = { enable = 1 }\n";
        for j in [2, 1, 3, 4, 5, 6] {
            extra += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"b\"\n");
        }
        extra += "[bus.models.b]\nvendor = 0xA55\nproduct = 0x402002\nrevision = 0x20001\n";
        extra += "tx = [\"0x6041\", \"0x6064\", \"0x2001:03/16\"]\n";
        extra += "startup = [{ object = \"0x6060\", type = \"i8\", value = 8 }]\n";
        let c = cell(&extra).unwrap();
        let plan = ChainPlan::from_cell(&c).unwrap();
        assert_eq!(plan.drive_positions().unwrap(), [4, 3, 5, 6, 7, 8]);
        assert_eq!(plan.slaves[1].identity, Identity { vendor: None, product: Some(0x808), revision: None });
        assert_eq!(plan.signals, [Signal { name: "enable".into(), position: 2, channel: 1, output: false }]);
        let d = plan.slaves[2].drive.as_ref().unwrap();
        assert_eq!(d.mapping.tx[0].entries[2], Entry::new(0x2001, 3, 16));
        assert_eq!(d.startup, vec![Startup { index: 0x6060, sub: 0, bytes: vec![8] }]);
        assert_eq!(d.mapping.rx, Mapping::standard().rx, "rx not given: the standard set");
    }

    #[test]
    fn an_unknown_object_without_its_length_is_refused() {
        let model = "[bus.models.x]\nvendor = 1\nproduct = 2\nrevision = 3\nrx = [\"0x6040\", \"0x2001\"]\n";
        let one = cell(&format!("{model}[[bus.slaves]]\njoint = 1\nmodel = \"x\"\n"));
        assert!(one.unwrap_err().to_string().contains("none moves joint 2"), "a drive for every joint");
        let mut all = model.to_string();
        for j in 1..=6 {
            all += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"x\"\n");
        }
        let e = ChainPlan::from_cell(&cell(&all).unwrap()).unwrap_err().to_string();
        assert!(e.contains("bus.models.x.rx[1]: object 0x2001 is not a CiA 402 object ravs knows"), "{e}");
    }

    #[test]
    fn a_model_takes_identity_and_default_pdos_from_an_esi_file() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../esi/tests/data/ravs-mock.xml");
        let with = |device: &str| {
            let mut extra = format!("[bus.models.e]\nesi = \"{file}\"\nesi_device = \"{device}\"\n");
            for j in 1..=6 {
                extra += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"e\"\n");
            }
            ChainPlan::from_cell(&cell(&extra).unwrap())
        };
        let plan = with("RAVS-DRIVE-B").unwrap();
        let s = &plan.slaves[0];
        assert_eq!(
            s.identity,
            Identity { vendor: Some(0x0A55), product: Some(0x0040_2002), revision: Some(0x0002_0001) }
        );
        let rx: Vec<u16> = s.drive.as_ref().unwrap().mapping.rx[0].entries.iter().map(|e| e.index).collect();
        assert_eq!(rx, [0x6040, 0x607A, 0x60FF, 0x6060], "the ESI's default RxPDO");
        let e = with("RAVS-DIO8").unwrap_err().to_string();
        assert!(e.contains("bus.models.e.esi_device: \"RAVS-DIO8\" has no DC mode that activates SYNC0"), "{e}");
        let e = with("RAVS-X").unwrap_err().to_string();
        assert!(e.contains("\"RAVS-X\" is not in") && e.contains("\"RAVS-DRIVE-FIXED\" (0x00402003)"), "{e}");
    }
}

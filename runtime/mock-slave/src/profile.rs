//! The kinds of slave the mock can be, modelled on the variety real chains show: CiA 402
//! drives with other default mappings, a fixed mapping, missing optional objects; a coupler
//! without a mailbox; a digital I/O terminal whose process data the SII describes.

use cia402::objects::*;

/// Vendor, product, revision and serial number, as SII words 0x08-0x0F hold them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Identity {
    /// Vendor ID.
    pub vendor: u32,
    /// Product code.
    pub product: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
}

/// The vendor ID of every mock profile (not a registered vendor's).
pub const VENDOR: u32 = 0x0000_0A55;

/// A profile's mapping objects as shipped: (mapping object, its entries), in order.
pub type Pdos = Vec<(u16, Vec<u32>)>;

/// What one mock slave is (`--slaves` names them, comma-separated).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// ravs's own drive: the standard mapping (11 output, 17 input bytes), fixed but
    /// accepting a rewrite with what it holds.
    Ravs,
    /// A drive with the 11-byte defaults common to drive families (controlword, target
    /// position, target velocity, mode; statusword, position, velocity, mode display), in
    /// four configurable RxPDOs and TxPDOs.
    DriveB,
    /// A drive whose mapping is fixed (controlword, target position; statusword, position,
    /// error code) and refuses every write to it with an SDO abort.
    Fixed,
    /// A configurable drive without 0x60F4 (following error) and 0x603F (error code).
    Minimal,
    /// A coupler: no mailbox, no process data.
    Coupler,
    /// An 8-channel digital I/O terminal without a mailbox: 8 output and 8 input bits, its
    /// PDOs described by its SII.
    Dio8,
}

impl Profile {
    /// Every profile.
    pub const ALL: [Profile; 6] =
        [Profile::Ravs, Profile::DriveB, Profile::Fixed, Profile::Minimal, Profile::Coupler, Profile::Dio8];

    /// The name `--slaves` takes.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Ravs => "drive",
            Profile::DriveB => "drive-b",
            Profile::Fixed => "drive-fixed",
            Profile::Minimal => "drive-minimal",
            Profile::Coupler => "coupler",
            Profile::Dio8 => "dio8",
        }
    }

    /// The profile of `name`.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|p| p.name() == name).ok_or_else(|| {
            let names: Vec<_> = Self::ALL.iter().map(|p| p.name()).collect();
            format!("unknown slave profile {name:?}: expected one of {}", names.join(", "))
        })
    }

    /// The name in its SII strings.
    pub fn device_name(self) -> &'static str {
        match self {
            Profile::Ravs => "ravs mock CiA402 drive",
            Profile::DriveB => "ravs mock CiA402 drive B",
            Profile::Fixed => "ravs mock CiA402 drive, fixed PDOs",
            Profile::Minimal => "ravs mock CiA402 drive, minimal",
            Profile::Coupler => "ravs mock coupler",
            Profile::Dio8 => "ravs mock 8-channel digital I/O",
        }
    }

    /// Vendor, product and revision (serial 0).
    pub fn identity(self) -> Identity {
        let (product, revision) = match self {
            Profile::Ravs => (0x0040_2001, 0x0001_0000),
            Profile::DriveB => (0x0040_2002, 0x0002_0001),
            Profile::Fixed => (0x0040_2003, 0x0001_0003),
            Profile::Minimal => (0x0040_2004, 0x0001_0000),
            Profile::Coupler => (0x0000_1100, 0x0001_0000),
            Profile::Dio8 => (0x0000_0808, 0x0001_0000),
        };
        Identity { vendor: VENDOR, product, revision, serial: 0 }
    }

    /// A CiA 402 drive (with a CoE mailbox).
    pub fn is_drive(self) -> bool {
        matches!(self, Profile::Ravs | Profile::DriveB | Profile::Fixed | Profile::Minimal)
    }

    /// Whether the drive's object dictionary holds `index` (communication objects aside).
    pub fn has_object(self, index: u16) -> bool {
        self.is_drive() && !(self == Profile::Minimal && matches!(index, FOLLOWING_ERROR | ERROR_CODE))
    }

    /// Whether its PDO mapping and assignment can be written.
    pub fn configurable(self) -> bool {
        matches!(self, Profile::DriveB | Profile::Minimal)
    }

    /// The mapping objects it has, each with its entries as shipped: RxPDOs then TxPDOs.
    pub fn pdos(self) -> (Pdos, Pdos) {
        let e = |index: u16| cia402::mapping::Entry::known(index).map_or(0, |e| e.raw());
        let list = |base: u16, first: Vec<u32>, n: u16| {
            let mut v = vec![(base, first)];
            v.extend((1..n).map(|k| (base + k, Vec::new())));
            v
        };
        match self {
            Profile::Ravs => {
                (vec![(RXPDO, cia402::RxPdo::MAPPING.to_vec())], vec![(TXPDO, cia402::TxPdo::MAPPING.to_vec())])
            }
            Profile::DriveB => (
                list(RXPDO, vec![e(CONTROLWORD), e(TARGET_POSITION), e(TARGET_VELOCITY), e(MODES_OF_OPERATION)], 4),
                list(TXPDO, vec![e(STATUSWORD), e(POSITION_ACTUAL), e(VELOCITY_ACTUAL), e(MODES_DISPLAY)], 4),
            ),
            Profile::Fixed => (
                vec![(RXPDO, vec![e(CONTROLWORD), e(TARGET_POSITION)])],
                vec![(TXPDO, vec![e(STATUSWORD), e(POSITION_ACTUAL), e(ERROR_CODE)])],
            ),
            Profile::Minimal => (
                list(RXPDO, vec![e(CONTROLWORD), e(MODES_OF_OPERATION), e(TARGET_POSITION), e(TARGET_VELOCITY)], 2),
                list(TXPDO, vec![e(STATUSWORD), e(MODES_DISPLAY), e(POSITION_ACTUAL), e(VELOCITY_ACTUAL)], 2),
            ),
            Profile::Coupler => (Vec::new(), Vec::new()),
            Profile::Dio8 => (
                vec![(RXPDO, (1..=8).map(|s| 0x7000_0001 | (s << 8)).collect())],
                vec![(TXPDO, (1..=8).map(|s| 0x6000_0001 | (s << 8)).collect())],
            ),
        }
    }

    /// Objects that may be mapped into an RxPDO (`rx`) or a TxPDO.
    pub fn mappable(self, index: u16, rx: bool) -> bool {
        let objects: &[u16] = if rx {
            &[CONTROLWORD, MODES_OF_OPERATION, TARGET_POSITION, TARGET_VELOCITY, 0x60B1, 0x60B2]
        } else {
            &[STATUSWORD, MODES_DISPLAY, POSITION_ACTUAL, VELOCITY_ACTUAL, 0x6077, FOLLOWING_ERROR, ERROR_CODE]
        };
        objects.contains(&index) && self.has_object(index)
    }

    /// Largest process data a SyncManager of this slave takes, bytes.
    pub const SM_MAX: usize = 24;
}

/// One slave as the mock runs it: the behaviour of a built-in [`Profile`] (its object
/// dictionary, mailbox, what may be mapped) with the identity, name and shipped mapping it
/// reports: the profile's own, or those of a device in an ESI file.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// The behaviour.
    pub profile: Profile,
    /// What `--slaves` called it: the profile's name or the ESI device's type.
    pub label: String,
    /// Vendor, product, revision (serial 0).
    pub identity: Identity,
    /// The name in its SII strings.
    pub name: String,
    /// Its mapping objects with their entries as shipped: RxPDOs, TxPDOs.
    pub pdos: (Pdos, Pdos),
    /// The mapping objects assigned to SM2 and SM3 as shipped.
    pub assigned: (Vec<u16>, Vec<u16>),
}

impl From<Profile> for Spec {
    fn from(p: Profile) -> Self {
        let (rx, tx) = p.pdos();
        let first = |l: &Pdos| l.first().map(|p| vec![p.0]).unwrap_or_default();
        Self {
            profile: p,
            label: p.name().into(),
            identity: p.identity(),
            name: p.device_name().into(),
            assigned: (first(&rx), first(&tx)),
            pdos: (rx, tx),
        }
    }
}

impl Spec {
    /// A CiA 402 drive as device `d` of an ESI file of vendor `vendor` describes it: its
    /// identity, name, PDOs (those with a SyncManager assigned), and configurable (as
    /// [`Profile::DriveB`]) unless its default PDOs are fixed or its CoE details deny PDO
    /// configuration (then as [`Profile::Fixed`]). Refused when it has
    /// no CoE, maps an object the mock's drives do not have, or does not fit a SyncManager.
    pub fn from_esi(vendor: u32, d: &esi::Device) -> Result<Self, String> {
        let what = format!("ESI device {} ({})", d.type_name, d.name);
        if !d.protocols.iter().any(|p| p == "CoE") {
            return Err(format!("{what}: no CoE mailbox, so not a CiA 402 drive the mock can be"));
        }
        let defaults = esi::Device::default_pdos;
        let fixed =
            defaults(&d.rx).chain(defaults(&d.tx)).all(|p| p.fixed) || d.coe.as_ref().is_some_and(|c| !c.pdo_config);
        let profile = if fixed { Profile::Fixed } else { Profile::DriveB };
        let mut pdos: (Pdos, Pdos) = (Vec::new(), Vec::new());
        for (list, out, is_rx) in [(&d.rx, &mut pdos.0, true), (&d.tx, &mut pdos.1, false)] {
            for p in list {
                let mut entries = Vec::new();
                for e in &p.entries {
                    if e.index != 0 && !profile.mappable(e.index, is_rx) {
                        return Err(format!(
                            "{what}: PDO {:#06x} maps {:#06x}:{:02x}, which the mock's drives cannot map there",
                            p.index, e.index, e.sub
                        ));
                    }
                    entries.push(((e.index as u32) << 16) | ((e.sub as u32) << 8) | e.bits as u32);
                }
                out.push((p.index, entries));
            }
            let bits: usize = defaults(list).flat_map(|p| &p.entries).map(|e| e.bits as usize).sum();
            if bits > 8 * Profile::SM_MAX {
                return Err(format!(
                    "{what}: {bits} bits of default PDOs, a SyncManager here takes {}",
                    8 * Profile::SM_MAX
                ));
            }
        }
        let indices = |l: &[esi::Pdo]| defaults(l).map(|p| p.index).collect::<Vec<_>>();
        Ok(Self {
            profile,
            label: d.type_name.clone(),
            identity: Identity { vendor, product: d.product, revision: d.revision, serial: 0 },
            name: d.name.clone(),
            pdos,
            assigned: (indices(&d.rx), indices(&d.tx)),
        })
    }
}

/// The chain `--slaves` gives: a count of ravs drives (`6`) or names (`coupler,dio8,drive-b`),
/// each a built-in profile or the type of a device in one of the ESI files `esi`.
pub fn parse_chain(spec: &str, esi: &[esi::EsiFile]) -> Result<Vec<Spec>, String> {
    if let Ok(n) = spec.trim().parse::<usize>() {
        return Ok(vec![Spec::from(Profile::Ravs); n]);
    }
    spec.split(',')
        .map(|s| {
            let s = s.trim();
            let device = esi.iter().find_map(|f| f.devices.iter().find(|d| d.type_name == s).map(|d| (f.vendor, d)));
            match device {
                Some((vendor, d)) => Spec::from_esi(vendor, d),
                None => Profile::parse(s).map(Spec::from).map_err(|e| {
                    let types: Vec<_> = esi.iter().flat_map(|f| &f.devices).map(|d| d.type_name.as_str()).collect();
                    if types.is_empty() { e } else { format!("{e}, or of the ESI devices {}", types.join(", ")) }
                }),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_are_read_from_counts_or_names() {
        let profiles =
            |spec: &str| parse_chain(spec, &[]).map(|l| l.into_iter().map(|s| s.profile).collect::<Vec<_>>());
        assert_eq!(profiles("3").unwrap(), vec![Profile::Ravs; 3]);
        assert_eq!(profiles("coupler, dio8,drive-b").unwrap(), vec![Profile::Coupler, Profile::Dio8, Profile::DriveB]);
        assert!(parse_chain("coupler,servo", &[]).unwrap_err().contains("unknown slave profile \"servo\""));
        for p in Profile::ALL {
            assert_eq!(Profile::parse(p.name()), Ok(p));
            let (rx, tx) = p.pdos();
            let bits = |l: &[(u16, Vec<u32>)]| l.iter().flat_map(|p| &p.1).map(|e| e & 0xFF).sum::<u32>() as usize;
            assert!(bits(&rx) <= 8 * Profile::SM_MAX && bits(&tx) <= 8 * Profile::SM_MAX);
        }
        assert!(!Profile::Minimal.mappable(FOLLOWING_ERROR, false) && Profile::DriveB.mappable(FOLLOWING_ERROR, false));
    }

    #[test]
    fn esi_devices_become_drives_with_their_identity_and_defaults_or_are_refused_saying_why() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../esi/tests/data/");
        let ours = esi::load(std::path::Path::new(&format!("{dir}ravs-mock.xml"))).unwrap();
        let acme = esi::load(std::path::Path::new(&format!("{dir}acme-servo.xml"))).unwrap();
        let files = [ours.clone(), acme.clone()];
        let chain = parse_chain("ACME-SERVO-7,RAVS-DRIVE-FIXED,coupler", &files).unwrap();
        let a = &chain[0];
        assert_eq!((a.profile, a.profile.configurable(), a.label.as_str()), (Profile::DriveB, true, "ACME-SERVO-7"));
        assert_eq!((a.identity.vendor, a.identity.product, a.identity.revision), (0x00AC_E000, 0x107, 0x0001_0002));
        assert_eq!(a.assigned, (vec![0x1600, 0x1601], vec![0x1A00]));
        assert_eq!(a.pdos.1.len(), 2, "the unassigned TxPDO is there to be mapped");
        assert_eq!((chain[1].profile, chain[1].profile.configurable()), (Profile::Fixed, false));
        assert_eq!(chain[2], Spec::from(Profile::Coupler));
        let e = parse_chain("ACME-SERVO-9", &files).unwrap_err();
        assert!(e.contains("ACME-SERVO-7") && e.contains("RAVS-DRIVE-B"), "{e}");
        // No mailbox: not a drive.
        let dio = ours.devices.iter().find(|d| d.protocols.is_empty()).unwrap();
        assert!(Spec::from_esi(ours.vendor, dio).unwrap_err().contains("no CoE mailbox"));
        // An object the mock's drives have not got.
        let mut odd = acme.devices[0].clone();
        odd.tx[0].entries[3].index = 0x2001;
        let e = Spec::from_esi(acme.vendor, &odd).unwrap_err();
        assert!(e.contains("ACME-SERVO-7") && e.contains("0x2001:00"), "{e}");
    }
}

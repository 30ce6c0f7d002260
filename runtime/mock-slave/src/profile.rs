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

/// The chain `--slaves` gives: a count of ravs drives (`6`) or profile names
/// (`coupler,dio8,drive-b,drive-b`).
pub fn parse_chain(spec: &str) -> Result<Vec<Profile>, String> {
    if let Ok(n) = spec.trim().parse::<usize>() {
        return Ok(vec![Profile::Ravs; n]);
    }
    spec.split(',').map(|s| Profile::parse(s.trim())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_are_read_from_counts_or_names() {
        assert_eq!(parse_chain("3").unwrap(), vec![Profile::Ravs; 3]);
        assert_eq!(
            parse_chain("coupler, dio8,drive-b").unwrap(),
            vec![Profile::Coupler, Profile::Dio8, Profile::DriveB]
        );
        assert!(parse_chain("coupler,servo").unwrap_err().contains("unknown slave profile \"servo\""));
        for p in Profile::ALL {
            assert_eq!(Profile::parse(p.name()), Ok(p));
            let (rx, tx) = p.pdos();
            let bits = |l: &[(u16, Vec<u32>)]| l.iter().flat_map(|p| &p.1).map(|e| e & 0xFF).sum::<u32>() as usize;
            assert!(bits(&rx) <= 8 * Profile::SM_MAX && bits(&tx) <= 8 * Profile::SM_MAX);
        }
        assert!(!Profile::Minimal.mappable(FOLLOWING_ERROR, false) && Profile::DriveB.mappable(FOLLOWING_ERROR, false));
    }
}

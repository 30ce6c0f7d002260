//! PDO mappings as CiA 301 keeps them (a SyncManager's assignment 0x1C12/0x1C13 lists PDOs,
//! each PDO 0x16xx/0x1Axx lists entries `index << 16 | sub << 8 | bits`), and the layout of a
//! drive's process data computed once from the mapping the drive reports: where each object
//! ravs uses sits, by bit offset and length, so the cycle never assumes a byte order of its own.

use crate::objects::{self, *};
use crate::{RxPdo, TxPdo, mode};

/// One mapped object: index, subindex and bit length. Index 0 is a gap of `bits` bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Entry {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub sub: u8,
    /// Bit length.
    pub bits: u8,
}

impl Entry {
    /// An entry.
    pub const fn new(index: u16, sub: u8, bits: u8) -> Self {
        Self { index, sub, bits }
    }

    /// The entry as a mapping object's sub holds it.
    ///
    /// ```
    /// use cia402::mapping::Entry;
    /// assert_eq!(Entry::new(0x6064, 0, 32).raw(), 0x6064_0020);
    /// assert_eq!(Entry::from_raw(0x6064_0020), Entry::new(0x6064, 0, 32));
    /// ```
    pub const fn raw(self) -> u32 {
        (self.index as u32) << 16 | (self.sub as u32) << 8 | self.bits as u32
    }

    /// The entry a mapping object's sub holds.
    pub const fn from_raw(raw: u32) -> Self {
        Self { index: (raw >> 16) as u16, sub: (raw >> 8) as u8, bits: raw as u8 }
    }

    /// A CiA 402 object ravs knows, at sub 0 with its own length.
    pub fn known(index: u16) -> Option<Self> {
        objects::bits(index).map(|bits| Self::new(index, 0, bits))
    }
}

impl std::fmt::Display for Entry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#06x}:{:02x}/{}", self.index, self.sub, self.bits)?;
        match objects::name(self.index) {
            Some(n) => write!(f, " {n}"),
            None if self.index == 0 => write!(f, " gap"),
            None => Ok(()),
        }
    }
}

/// One PDO: its mapping object and what it maps, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pdo {
    /// Mapping object: 0x1600.. for an RxPDO, 0x1A00.. for a TxPDO.
    pub index: u16,
    /// The mapped objects.
    pub entries: Vec<Entry>,
}

/// What a drive's two process-data SyncManagers carry: the PDOs assigned to SM2 (outputs,
/// RxPDOs) and to SM3 (inputs, TxPDOs), in assignment order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mapping {
    /// RxPDOs (0x1C12).
    pub rx: Vec<Pdo>,
    /// TxPDOs (0x1C13).
    pub tx: Vec<Pdo>,
}

impl Mapping {
    /// The mapping ravs asks of a drive unless the cell file says otherwise: one RxPDO 0x1600
    /// (controlword, mode, target position and velocity: 11 bytes) and one TxPDO 0x1A00
    /// (statusword, mode display, position and velocity actual, following error, error code:
    /// 17 bytes).
    pub fn standard() -> Self {
        Self {
            rx: vec![Pdo { index: RXPDO, entries: RxPdo::MAPPING.iter().map(|e| Entry::from_raw(*e)).collect() }],
            tx: vec![Pdo { index: TXPDO, entries: TxPdo::MAPPING.iter().map(|e| Entry::from_raw(*e)).collect() }],
        }
    }

    /// Bits of outputs (`rx`) or inputs.
    pub fn bits(pdos: &[Pdo]) -> u32 {
        pdos.iter().flat_map(|p| &p.entries).map(|e| e.bits as u32).sum()
    }

    /// Every entry of `pdos` in order, with its PDO and its bit offset from the start of the
    /// slave's outputs or inputs.
    ///
    /// ```
    /// use cia402::mapping::Mapping;
    /// let m = Mapping::standard();
    /// let (pdo, offset, e) = Mapping::placed(&m.tx).nth(2).unwrap();
    /// assert_eq!((pdo, offset, e.index), (0x1A00, 24, 0x6064));
    /// ```
    pub fn placed(pdos: &[Pdo]) -> impl Iterator<Item = (u16, u32, Entry)> + '_ {
        pdos.iter().flat_map(|p| p.entries.iter().map(move |e| (p.index, *e))).scan(0u32, |at, (pdo, e)| {
            let offset = *at;
            *at += e.bits as u32;
            Some((pdo, offset, e))
        })
    }
}

/// Where one object sits in a slave's outputs or inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Bit offset from the start of the slave's outputs or inputs.
    pub offset: u32,
    /// Bit length (8, 16 or 32 for the objects ravs uses).
    pub bits: u8,
}

impl Field {
    /// Reads the field (little-endian, as CoE packs it), zero-extended.
    ///
    /// ```
    /// use cia402::mapping::Field;
    /// assert_eq!(Field { offset: 8, bits: 16 }.read(&[0xAA, 0x34, 0x12]), 0x1234);
    /// assert_eq!(Field { offset: 4, bits: 8 }.read(&[0x50, 0x0A]), 0xA5);
    /// ```
    pub fn read(&self, b: &[u8]) -> u32 {
        let (byte, shift) = ((self.offset / 8) as usize, self.offset % 8);
        let n = (shift + self.bits as u32).div_ceil(8) as usize;
        let mut v = 0u64;
        for (k, x) in b[byte..byte + n].iter().enumerate() {
            v |= (*x as u64) << (8 * k);
        }
        ((v >> shift) & ((1u64 << self.bits) - 1)) as u32
    }

    /// Writes the low `bits` of `value` into the field, leaving the bits around it as they are.
    pub fn write(&self, b: &mut [u8], value: u32) {
        let (byte, shift) = ((self.offset / 8) as usize, self.offset % 8);
        let n = (shift + self.bits as u32).div_ceil(8) as usize;
        let mask = ((1u64 << self.bits) - 1) << shift;
        let v = ((value as u64) << shift) & mask;
        for (k, x) in b[byte..byte + n].iter_mut().enumerate() {
            let m = (mask >> (8 * k)) as u8;
            *x = (*x & !m) | (v >> (8 * k)) as u8;
        }
    }

    /// The field read as a signed value of its length.
    pub fn read_signed(&self, b: &[u8]) -> i32 {
        let v = self.read(b);
        let unused = 32 - self.bits as u32;
        ((v << unused) as i32) >> unused
    }
}

/// Why a mapping cannot drive an axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// A required object is not mapped.
    Missing {
        /// The object.
        index: u16,
        /// Which way: "RxPDO" or "TxPDO".
        direction: &'static str,
        /// Why it is required.
        why: &'static str,
    },
    /// An object is mapped with another length than its type has.
    Length {
        /// The object.
        index: u16,
        /// Bits mapped.
        bits: u8,
        /// Bits of its type.
        expected: u8,
    },
    /// An object is mapped twice.
    Twice {
        /// The object.
        index: u16,
    },
}

impl std::fmt::Display for LayoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LayoutError::Missing { index, direction, why } => {
                write!(f, "{} is not in its {direction} mapping ({why})", describe(*index))
            }
            LayoutError::Length { index, bits, expected } => {
                write!(f, "{} is mapped with {bits} bits, its type has {expected}", describe(*index))
            }
            LayoutError::Twice { index } => write!(f, "{} is mapped twice", describe(*index)),
        }
    }
}

impl std::error::Error for LayoutError {}

/// Where the objects ravs writes sit in a drive's outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RxLayout {
    /// 0x6040.
    pub controlword: Field,
    /// 0x6060, when mapped (else the mode is set once over SDO).
    pub mode: Option<Field>,
    /// 0x607A, required for CSP.
    pub target_position: Option<Field>,
    /// 0x60FF, required for CSV.
    pub target_velocity: Option<Field>,
    /// Bytes of outputs the mapping fills.
    pub bytes: usize,
}

/// Where the objects ravs reads sit in a drive's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TxLayout {
    /// 0x6041.
    pub statusword: Field,
    /// 0x6061, when mapped.
    pub mode: Option<Field>,
    /// 0x6064.
    pub position: Field,
    /// 0x606C, when mapped.
    pub velocity: Option<Field>,
    /// 0x60F4, when mapped (else no following-error check here: the drive's own remains).
    pub following_error: Option<Field>,
    /// 0x603F, when mapped (else read over SDO on a fault).
    pub error_code: Option<Field>,
    /// Bytes of inputs the mapping fills.
    pub bytes: usize,
}

/// A drive's process-data layout: computed once from the mapping it reports, then used by
/// every cycle (nothing is looked up per cycle).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Outputs.
    pub rx: RxLayout,
    /// Inputs.
    pub tx: TxLayout,
}

/// The fields of `pdos` by object (sub 0), checked for length and duplicates.
fn fields(pdos: &[Pdo]) -> Result<(Vec<(u16, Field)>, usize), LayoutError> {
    let mut out: Vec<(u16, Field)> = Vec::new();
    for (_, offset, e) in Mapping::placed(pdos) {
        if e.index != 0 && e.sub == 0 {
            if let Some(expected) = objects::bits(e.index).filter(|b| *b != e.bits) {
                return Err(LayoutError::Length { index: e.index, bits: e.bits, expected });
            }
            if out.iter().any(|(i, _)| *i == e.index) {
                return Err(LayoutError::Twice { index: e.index });
            }
            out.push((e.index, Field { offset, bits: e.bits }));
        }
    }
    Ok((out, (Mapping::bits(pdos).div_ceil(8)) as usize))
}

impl Layout {
    /// The objects a drive run in `drive_mode` cannot do without: controlword, statusword,
    /// position actual value, and the target position (CSP) or velocity (CSV).
    pub fn required(drive_mode: i8) -> [u16; 4] {
        let target = if drive_mode == mode::CSV { TARGET_VELOCITY } else { TARGET_POSITION };
        [CONTROLWORD, STATUSWORD, POSITION_ACTUAL, target]
    }

    /// The layout of `mapping` for a drive run in `mode` ([`mode::CSP`] or [`mode::CSV`]):
    /// 0x6040, 0x6041 and 0x6064 are required, and 0x607A for CSP or 0x60FF for CSV; the
    /// rest is optional.
    ///
    /// ```
    /// use cia402::mapping::{Layout, Mapping};
    /// let l = Layout::new(&Mapping::standard(), cia402::mode::CSP).unwrap();
    /// assert_eq!((l.rx.bytes, l.tx.bytes), (11, 17));
    /// assert_eq!(l.tx.position.offset, 24);
    /// ```
    pub fn new(mapping: &Mapping, drive_mode: i8) -> Result<Self, LayoutError> {
        let (rx, rx_bytes) = fields(&mapping.rx)?;
        let (tx, tx_bytes) = fields(&mapping.tx)?;
        let find = |l: &[(u16, Field)], index: u16| l.iter().find(|(i, _)| *i == index).map(|(_, f)| *f);
        let need = |l: &[(u16, Field)], index: u16, direction: &'static str, why: &'static str| {
            find(l, index).ok_or(LayoutError::Missing { index, direction, why })
        };
        let rx = RxLayout {
            controlword: need(&rx, CONTROLWORD, "RxPDO", "the power state machine needs it")?,
            mode: find(&rx, MODES_OF_OPERATION),
            target_position: match drive_mode {
                mode::CSP => Some(need(&rx, TARGET_POSITION, "RxPDO", "cyclic synchronous position needs it")?),
                _ => find(&rx, TARGET_POSITION),
            },
            target_velocity: match drive_mode {
                mode::CSV => Some(need(&rx, TARGET_VELOCITY, "RxPDO", "cyclic synchronous velocity needs it")?),
                _ => find(&rx, TARGET_VELOCITY),
            },
            bytes: rx_bytes,
        };
        let tx = TxLayout {
            statusword: need(&tx, STATUSWORD, "TxPDO", "the power state machine needs it")?,
            mode: find(&tx, MODES_DISPLAY),
            position: need(&tx, POSITION_ACTUAL, "TxPDO", "the arm's joint positions come from it")?,
            velocity: find(&tx, VELOCITY_ACTUAL),
            following_error: find(&tx, FOLLOWING_ERROR),
            error_code: find(&tx, ERROR_CODE),
            bytes: tx_bytes,
        };
        Ok(Self { rx, tx })
    }
}

impl RxLayout {
    /// Writes the mapped fields of `rx` into a drive's outputs (at least [`Self::bytes`] long).
    pub fn write(&self, out: &mut [u8], rx: &RxPdo) {
        self.controlword.write(out, rx.controlword as u32);
        if let Some(f) = self.mode {
            f.write(out, rx.mode as u8 as u32);
        }
        if let Some(f) = self.target_position {
            f.write(out, rx.target_position as u32);
        }
        if let Some(f) = self.target_velocity {
            f.write(out, rx.target_velocity as u32);
        }
    }
}

impl TxLayout {
    /// Reads a drive's inputs (at least [`Self::bytes`] long); objects not mapped read 0.
    pub fn read(&self, b: &[u8]) -> TxPdo {
        let signed = |f: Option<Field>| f.map_or(0, |f| f.read_signed(b));
        TxPdo {
            statusword: self.statusword.read(b) as u16,
            mode: signed(self.mode) as i8,
            position: self.position.read_signed(b),
            velocity: signed(self.velocity),
            following_error: signed(self.following_error),
            error_code: self.error_code.map_or(0, |f| f.read(b) as u16),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pdo(index: u16, objects: &[u16]) -> Pdo {
        Pdo { index, entries: objects.iter().map(|i| Entry::known(*i).unwrap()).collect() }
    }

    #[test]
    fn fields_are_found_by_object_whatever_the_order() {
        // Another drive family's 11-byte defaults: position before mode.
        let m = Mapping {
            rx: vec![pdo(0x1600, &[CONTROLWORD, TARGET_POSITION, TARGET_VELOCITY, MODES_OF_OPERATION])],
            tx: vec![pdo(0x1A00, &[STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL, MODES_DISPLAY])],
        };
        let l = Layout::new(&m, mode::CSP).unwrap();
        assert_eq!((l.rx.bytes, l.tx.bytes), (11, 11));
        let mut out = [0u8; 11];
        let rx = RxPdo { controlword: 0x000F, mode: 8, target_position: -2, target_velocity: 0x0102_0304 };
        l.rx.write(&mut out, &rx);
        assert_eq!(out, [0x0F, 0, 0xFE, 0xFF, 0xFF, 0xFF, 4, 3, 2, 1, 8]);
        let inputs = [0x37, 0x06, 0x10, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 9];
        let tx = l.tx.read(&inputs);
        assert_eq!((tx.statusword, tx.position, tx.velocity, tx.mode), (0x0637, 16, -1, 9));
        assert_eq!((tx.following_error, tx.error_code, l.tx.error_code), (0, 0, None));
    }

    #[test]
    fn gaps_and_bit_offsets_are_honoured() {
        let mut rx = pdo(0x1600, &[CONTROLWORD, TARGET_POSITION]);
        rx.entries.insert(1, Entry::new(0, 0, 4));
        let m = Mapping { rx: vec![rx], tx: vec![pdo(0x1A00, &[STATUSWORD, POSITION_ACTUAL])] };
        let l = Layout::new(&m, mode::CSP).unwrap();
        let f = l.rx.target_position.unwrap();
        assert_eq!((f.offset, l.rx.bytes), (20, 7));
        let mut out = [0xFFu8; 7];
        f.write(&mut out, 0x1234_5678);
        assert_eq!(f.read(&out), 0x1234_5678);
        assert_eq!(out[2] & 0x0F, 0x0F, "the gap's bits are left alone");
        assert_eq!(Field { offset: 3, bits: 8 }.read_signed(&[0xF8, 0x07]), -1);
    }

    #[test]
    fn what_cannot_drive_an_axis_is_named() {
        let m = Mapping {
            rx: vec![pdo(0x1600, &[CONTROLWORD, TARGET_POSITION])],
            tx: vec![pdo(0x1A00, &[STATUSWORD, POSITION_ACTUAL])],
        };
        assert!(Layout::new(&m, mode::CSP).is_ok());
        let e = Layout::new(&m, mode::CSV).unwrap_err();
        assert_eq!(
            e,
            LayoutError::Missing {
                index: TARGET_VELOCITY,
                direction: "RxPDO",
                why: "cyclic synchronous velocity needs it"
            }
        );
        assert!(e.to_string().starts_with("0x60ff (target velocity) is not in its RxPDO mapping"), "{e}");
        let mut bad = m.clone();
        bad.tx[0].entries[1].bits = 16;
        assert_eq!(
            Layout::new(&bad, mode::CSP).unwrap_err(),
            LayoutError::Length { index: POSITION_ACTUAL, bits: 16, expected: 32 }
        );
        let mut twice = m;
        twice.rx.push(pdo(0x1601, &[CONTROLWORD]));
        assert_eq!(Layout::new(&twice, mode::CSP).unwrap_err(), LayoutError::Twice { index: CONTROLWORD });
    }

    #[test]
    fn the_standard_mapping_packs_the_objects_in_order() {
        let l = Layout::new(&Mapping::standard(), mode::CSP).unwrap();
        let b = [0x37, 0x06, 8, 0, 0, 0, 0x80, 0xFB, 0xFF, 0xFF, 0xFF, 9, 0, 0, 0, 0x11, 0x86];
        let tx = TxPdo {
            statusword: 0x0637,
            mode: 8,
            position: i32::MIN,
            velocity: -5,
            following_error: 9,
            error_code: 0x8611,
        };
        assert_eq!(l.tx.read(&b), tx);
        let mut out = [0u8; RxPdo::SIZE];
        l.rx.write(
            &mut out,
            &RxPdo { controlword: 0x1F, mode: -3, target_position: -123_456_789, target_velocity: 77 },
        );
        assert_eq!(out, [0x1F, 0, 0xFD, 0xEB, 0x32, 0xA4, 0xF8, 77, 0, 0, 0]);
    }
}

//! The slave information interface: the EEPROM image SOEM reads at scan time (identity,
//! mailbox layout, then the categories: strings, general, FMMU, SyncManager, PDOs).

use crate::layout::{MBX_IN, MBX_LEN, MBX_OUT, PD_IN, PD_OUT};
use cia402::{RxPdo, TxPdo};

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

/// Category types (ETG.1000.6 table 19).
mod category {
    pub const STRINGS: u16 = 10;
    pub const GENERAL: u16 = 30;
    pub const FMMU: u16 = 40;
    pub const SYNC_MANAGER: u16 = 41;
    pub const TXPDO: u16 = 50;
    pub const RXPDO: u16 = 51;
    pub const END: u16 = 0xFFFF;
}

/// Mailbox protocols word (0x1C): CoE.
const MBX_PROTO_COE: u16 = 0x0004;
/// CoE details in the general category: SDO and PDO assignment (no SDO information, no
/// complete access and a fixed mapping, as the mock implements).
const COE_DETAILS: u8 = 0x01 | 0x04;

/// The EEPROM content of one drive, as bytes (little-endian words).
pub fn image(id: &Identity, name: &str) -> Vec<u8> {
    let mut w = [0u16; 0x40];
    w[0x00] = 0x0C80; // PDI control: no PDI (the mock's application sits behind the registers)
    w[0x08] = id.vendor as u16;
    w[0x09] = (id.vendor >> 16) as u16;
    w[0x0A] = id.product as u16;
    w[0x0B] = (id.product >> 16) as u16;
    w[0x0C] = id.revision as u16;
    w[0x0D] = (id.revision >> 16) as u16;
    w[0x0E] = id.serial as u16;
    w[0x0F] = (id.serial >> 16) as u16;
    w[0x18] = MBX_OUT;
    w[0x19] = MBX_LEN;
    w[0x1A] = MBX_IN;
    w[0x1B] = MBX_LEN;
    w[0x1C] = MBX_PROTO_COE;
    w[0x3E] = 0x0001; // EEPROM size: 2 kbit units - 1
    w[0x3F] = 0x0001; // version
    let mut bytes: Vec<u8> = w.iter().flat_map(|v| v.to_le_bytes()).collect();

    let mut strings = vec![1u8, name.len() as u8];
    strings.extend_from_slice(name.as_bytes());
    push_category(&mut bytes, category::STRINGS, &strings);

    let mut general = [0u8; 32];
    general[3] = 1; // name: string 1
    general[5] = COE_DETAILS;
    push_category(&mut bytes, category::GENERAL, &general);

    // FMMU 0 outputs, 1 inputs, 2 mailbox state, 3 unused.
    push_category(&mut bytes, category::FMMU, &[1, 2, 3, 0xFF]);

    let mut sms = Vec::new();
    for (start, len, control, enable) in [
        (MBX_OUT, MBX_LEN, 0x26u8, 1u8),
        (MBX_IN, MBX_LEN, 0x22, 1),
        (PD_OUT, RxPdo::SIZE as u16, 0x64, 1),
        (PD_IN, TxPdo::SIZE as u16, 0x20, 1),
    ] {
        sms.extend_from_slice(&start.to_le_bytes());
        sms.extend_from_slice(&len.to_le_bytes());
        sms.extend_from_slice(&[control, 0, enable, 0]);
    }
    push_category(&mut bytes, category::SYNC_MANAGER, &sms);

    push_category(&mut bytes, category::TXPDO, &pdo_category(cia402::objects::TXPDO, 3, &TxPdo::MAPPING));
    push_category(&mut bytes, category::RXPDO, &pdo_category(cia402::objects::RXPDO, 2, &RxPdo::MAPPING));
    bytes.extend_from_slice(&category::END.to_le_bytes());
    bytes
}

/// A PDO category: the PDO's header, then one 8-byte entry per mapped object.
fn pdo_category(index: u16, sm: u8, mapping: &[u32]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&index.to_le_bytes());
    b.extend_from_slice(&[mapping.len() as u8, sm, 0, 0, 0, 0]);
    for &e in mapping {
        b.extend_from_slice(&((e >> 16) as u16).to_le_bytes());
        b.extend_from_slice(&[(e >> 8) as u8, 0, 0, e as u8, 0, 0]);
    }
    b
}

/// Appends a category (type, size in words, data padded to a whole word).
fn push_category(bytes: &mut Vec<u8>, kind: u16, data: &[u8]) {
    let words = data.len().div_ceil(2);
    bytes.extend_from_slice(&kind.to_le_bytes());
    bytes.extend_from_slice(&(words as u16).to_le_bytes());
    bytes.extend_from_slice(data);
    if data.len() % 2 == 1 {
        bytes.push(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walks the categories the way SOEM's `ecx_siifind` does.
    fn find(b: &[u8], cat: u16) -> Option<usize> {
        let word = |a: usize| u16::from_le_bytes([b[a], b[a + 1]]);
        let mut a = 0x80;
        loop {
            let kind = word(a);
            if kind == cat {
                return Some(a + 2);
            }
            if kind == 0xFFFF {
                return None;
            }
            a += 4 + 2 * word(a + 2) as usize;
        }
    }

    #[test]
    fn categories_are_where_a_master_looks() {
        let id = Identity { vendor: 0x0A55, product: 0x0040_2001, revision: 7, serial: 42 };
        let b = image(&id, "drive");
        assert_eq!(u32::from_le_bytes(b[0x10..0x14].try_into().unwrap()), 0x0A55);
        assert_eq!(u32::from_le_bytes(b[0x14..0x18].try_into().unwrap()), 0x0040_2001);
        let s = find(&b, 10).unwrap();
        assert_eq!(&b[s + 2..s + 4], &[1, 5]);
        assert_eq!(&b[s + 4..s + 9], b"drive");
        let g = find(&b, 30).unwrap();
        assert_eq!(b[g + 7], COE_DETAILS); // SOEM reads CoE details at +7 from the size word
        let sm = find(&b, 41).unwrap();
        assert_eq!(u16::from_le_bytes([b[sm], b[sm + 1]]), 16, "four SMs, four words each");
        assert_eq!(u16::from_le_bytes([b[sm + 2 + 16], b[sm + 3 + 16]]), PD_OUT);
        assert!(find(&b, 50).is_some() && find(&b, 51).is_some());
        assert!(find(&b, 0x1234).is_none());
    }
}

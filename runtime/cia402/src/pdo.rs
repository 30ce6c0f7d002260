//! The values ravs writes to and reads from a drive each cycle, and the standard mapping that
//! carries them (one RxPDO 0x1600, one TxPDO 0x1A00). Where they sit in a given drive's process
//! data is its [`crate::mapping::Layout`].

use crate::objects::*;

const fn entry(index: u16, sub: u8, bits: u8) -> u32 {
    crate::mapping::Entry::new(index, sub, bits).raw()
}

/// What the master sends a drive each cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RxPdo {
    /// 0x6040.
    pub controlword: u16,
    /// 0x6060.
    pub mode: i8,
    /// 0x607A, counts.
    pub target_position: i32,
    /// 0x60FF, counts/s.
    pub target_velocity: i32,
}

impl RxPdo {
    /// Bytes of the standard RxPDO.
    pub const SIZE: usize = 11;
    /// The entries of the standard RxPDO 0x1600, in order.
    pub const MAPPING: [u32; 4] = [
        entry(CONTROLWORD, 0, 16),
        entry(MODES_OF_OPERATION, 0, 8),
        entry(TARGET_POSITION, 0, 32),
        entry(TARGET_VELOCITY, 0, 32),
    ];
}

/// What a drive reports each cycle (0 for an object its mapping lacks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TxPdo {
    /// 0x6041.
    pub statusword: u16,
    /// 0x6061.
    pub mode: i8,
    /// 0x6064, counts.
    pub position: i32,
    /// 0x606C, counts/s.
    pub velocity: i32,
    /// 0x60F4, counts.
    pub following_error: i32,
    /// 0x603F.
    pub error_code: u16,
}

impl TxPdo {
    /// Bytes of the standard TxPDO.
    pub const SIZE: usize = 17;
    /// The entries of the standard TxPDO 0x1A00, in order.
    pub const MAPPING: [u32; 6] = [
        entry(STATUSWORD, 0, 16),
        entry(MODES_DISPLAY, 0, 8),
        entry(POSITION_ACTUAL, 0, 32),
        entry(VELOCITY_ACTUAL, 0, 32),
        entry(FOLLOWING_ERROR, 0, 32),
        entry(ERROR_CODE, 0, 16),
    ];
}

/// Bits of a mapping, summed as SOEM does to size the SyncManager.
pub fn bits(mapping: &[u32]) -> u32 {
    mapping.iter().map(|e| e & 0xFF).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_their_mappings() {
        assert_eq!(bits(&RxPdo::MAPPING) as usize, RxPdo::SIZE * 8);
        assert_eq!(bits(&TxPdo::MAPPING) as usize, TxPdo::SIZE * 8);
    }
}

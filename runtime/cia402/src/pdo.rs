//! The process data ravs maps on every drive: one RxPDO (0x1600) and one TxPDO (0x1A00),
//! packed little-endian as CoE transfers them.

use crate::objects::*;

/// One mapping entry as 0x16xx/0x1Axx hold it: index << 16 | subindex << 8 | bit length.
pub const fn entry(index: u16, sub: u8, bits: u8) -> u32 {
    (index as u32) << 16 | (sub as u32) << 8 | bits as u32
}

/// What the master sends each cycle (RxPDO 0x1600).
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
    /// Bytes on the bus.
    pub const SIZE: usize = 11;
    /// The mapping entries of 0x1600, in order.
    pub const MAPPING: [u32; 4] = [
        entry(CONTROLWORD, 0, 16),
        entry(MODES_OF_OPERATION, 0, 8),
        entry(TARGET_POSITION, 0, 32),
        entry(TARGET_VELOCITY, 0, 32),
    ];

    /// Writes the PDO into `b` (at least [`Self::SIZE`] bytes).
    pub fn write(&self, b: &mut [u8]) {
        b[0..2].copy_from_slice(&self.controlword.to_le_bytes());
        b[2] = self.mode as u8;
        b[3..7].copy_from_slice(&self.target_position.to_le_bytes());
        b[7..11].copy_from_slice(&self.target_velocity.to_le_bytes());
    }

    /// Reads the PDO from `b` (at least [`Self::SIZE`] bytes).
    pub fn read(b: &[u8]) -> Self {
        Self {
            controlword: u16::from_le_bytes([b[0], b[1]]),
            mode: b[2] as i8,
            target_position: i32::from_le_bytes([b[3], b[4], b[5], b[6]]),
            target_velocity: i32::from_le_bytes([b[7], b[8], b[9], b[10]]),
        }
    }
}

/// What each drive reports each cycle (TxPDO 0x1A00).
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
    /// Bytes on the bus.
    pub const SIZE: usize = 17;
    /// The mapping entries of 0x1A00, in order.
    pub const MAPPING: [u32; 6] = [
        entry(STATUSWORD, 0, 16),
        entry(MODES_DISPLAY, 0, 8),
        entry(POSITION_ACTUAL, 0, 32),
        entry(VELOCITY_ACTUAL, 0, 32),
        entry(FOLLOWING_ERROR, 0, 32),
        entry(ERROR_CODE, 0, 16),
    ];

    /// Writes the PDO into `b` (at least [`Self::SIZE`] bytes).
    pub fn write(&self, b: &mut [u8]) {
        b[0..2].copy_from_slice(&self.statusword.to_le_bytes());
        b[2] = self.mode as u8;
        b[3..7].copy_from_slice(&self.position.to_le_bytes());
        b[7..11].copy_from_slice(&self.velocity.to_le_bytes());
        b[11..15].copy_from_slice(&self.following_error.to_le_bytes());
        b[15..17].copy_from_slice(&self.error_code.to_le_bytes());
    }

    /// Reads the PDO from `b` (at least [`Self::SIZE`] bytes).
    pub fn read(b: &[u8]) -> Self {
        let i32_at = |o: usize| i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        Self {
            statusword: u16::from_le_bytes([b[0], b[1]]),
            mode: b[2] as i8,
            position: i32_at(3),
            velocity: i32_at(7),
            following_error: i32_at(11),
            error_code: u16::from_le_bytes([b[15], b[16]]),
        }
    }
}

/// Bits of a mapping, summed as SOEM does to size the SyncManager.
pub fn bits(mapping: &[u32]) -> u32 {
    mapping.iter().map(|e| e & 0xFF).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_match_their_mappings() {
        assert_eq!(bits(&RxPdo::MAPPING) as usize, RxPdo::SIZE * 8);
        assert_eq!(bits(&TxPdo::MAPPING) as usize, TxPdo::SIZE * 8);
        let rx = RxPdo { controlword: 0x1F, mode: -3, target_position: -123_456_789, target_velocity: 77 };
        let mut b = [0u8; RxPdo::SIZE];
        rx.write(&mut b);
        assert_eq!(RxPdo::read(&b), rx);
        let tx = TxPdo {
            statusword: 0x0637,
            mode: 8,
            position: i32::MIN,
            velocity: -5,
            following_error: 9,
            error_code: 0x8611,
        };
        let mut b = [0u8; TxPdo::SIZE];
        tx.write(&mut b);
        assert_eq!(TxPdo::read(&b), tx);
        assert_eq!(b[15..17], [0x11, 0x86]);
    }
}

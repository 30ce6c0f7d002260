//! CANopen over EtherCAT: the SDO server behind the mailbox. Expedited and normal
//! (unsegmented) upload and download of the objects a CiA 402 drive needs for PDO assignment
//! and identification; anything else gets the SDO abort code a real drive would send.

use crate::drive::Drive;
use crate::sii::Identity;
use cia402::objects::*;
use cia402::{RxPdo, TxPdo};

/// SDO abort codes (CiA 301).
pub mod abort {
    /// Toggle bit not alternated / unsupported command.
    pub const COMMAND: u32 = 0x0504_0001;
    /// Attempt to write a read-only object.
    pub const READ_ONLY: u32 = 0x0601_0002;
    /// Object does not exist.
    pub const NO_OBJECT: u32 = 0x0602_0000;
    /// Data length does not match.
    pub const LENGTH: u32 = 0x0607_0010;
    /// Subindex does not exist.
    pub const NO_SUBINDEX: u32 = 0x0609_0011;
    /// Value out of range.
    pub const RANGE: u32 = 0x0609_0030;
    /// Not possible in the present device state.
    pub const STATE: u32 = 0x0800_0022;
    /// Complete access is not supported.
    pub const COMPLETE_ACCESS: u32 = 0x0601_0000;
}

/// CoE services (upper 4 bits of the CoE header).
const SDO_REQUEST: u16 = 2;
const SDO_RESPONSE: u16 = 3;

/// The writable part of the object dictionary: the PDO assignments.
#[derive(Clone, Debug)]
pub struct Dictionary {
    identity: Identity,
    /// 0x1C12 entries (0 or 0x1600).
    pub rx_assign: Vec<u16>,
    /// 0x1C13 entries (0 or 0x1A00).
    pub tx_assign: Vec<u16>,
}

impl Dictionary {
    /// The dictionary of a drive with this identity, PDOs assigned as shipped.
    pub fn new(identity: Identity) -> Self {
        Self { identity, rx_assign: vec![RXPDO], tx_assign: vec![TXPDO] }
    }

    /// Bytes of outputs (SM2) the present assignment maps.
    pub fn output_bytes(&self) -> usize {
        self.rx_assign.len() * RxPdo::SIZE
    }

    /// Bytes of inputs (SM3) the present assignment maps.
    pub fn input_bytes(&self) -> usize {
        self.tx_assign.len() * TxPdo::SIZE
    }

    /// Value of (index, sub) as little-endian bytes.
    fn read(&self, drive: &Drive, index: u16, sub: u8) -> Result<Vec<u8>, u32> {
        let u8v = |v: u8| Ok(vec![v]);
        let u16v = |v: u16| Ok(v.to_le_bytes().to_vec());
        let u32v = |v: u32| Ok(v.to_le_bytes().to_vec());
        let tx = drive.tx();
        let list = |l: &[u16]| match sub {
            0 => u8v(l.len() as u8),
            s if (s as usize) <= l.len() => u16v(l[s as usize - 1]),
            _ => Err(abort::NO_SUBINDEX),
        };
        let mapping = |m: &[u32]| match sub {
            0 => u8v(m.len() as u8),
            s if (s as usize) <= m.len() => u32v(m[s as usize - 1]),
            _ => Err(abort::NO_SUBINDEX),
        };
        let only0 = |v: Result<Vec<u8>, u32>| if sub == 0 { v } else { Err(abort::NO_SUBINDEX) };
        let id = &self.identity;
        match index {
            DEVICE_TYPE => only0(u32v(DEVICE_TYPE_SERVO)),
            0x1018 => match sub {
                0 => u8v(4),
                1 => u32v(id.vendor),
                2 => u32v(id.product),
                3 => u32v(id.revision),
                4 => u32v(id.serial),
                _ => Err(abort::NO_SUBINDEX),
            },
            SM_COMM_TYPE => match sub {
                0 => u8v(4),
                1..=4 => u8v(sub), // SM0 mailbox out, SM1 mailbox in, SM2 outputs, SM3 inputs
                _ => Err(abort::NO_SUBINDEX),
            },
            SM2_ASSIGN => list(&self.rx_assign),
            SM3_ASSIGN => list(&self.tx_assign),
            RXPDO => mapping(&RxPdo::MAPPING),
            TXPDO => mapping(&TxPdo::MAPPING),
            STATUSWORD => only0(u16v(tx.statusword)),
            MODES_DISPLAY => only0(u8v(tx.mode as u8)),
            POSITION_ACTUAL => only0(u32v(tx.position as u32)),
            VELOCITY_ACTUAL => only0(u32v(tx.velocity as u32)),
            FOLLOWING_ERROR => only0(u32v(tx.following_error as u32)),
            ERROR_CODE => only0(u16v(tx.error_code)),
            FOLLOWING_ERROR_WINDOW => only0(u32v(drive.following_window)),
            _ => Err(abort::NO_OBJECT),
        }
    }

    /// Writes (index, sub); `preop` says whether the slave is in PRE-OP (assignments may only
    /// change there).
    fn write(&mut self, drive: &mut Drive, index: u16, sub: u8, data: &[u8], preop: bool) -> Result<(), u32> {
        let want = |n: usize| if data.len() == n { Ok(()) } else { Err(abort::LENGTH) };
        match index {
            SM2_ASSIGN | SM3_ASSIGN => {
                if !preop {
                    return Err(abort::STATE);
                }
                let (list, pdo) =
                    if index == SM2_ASSIGN { (&mut self.rx_assign, RXPDO) } else { (&mut self.tx_assign, TXPDO) };
                match sub {
                    0 => {
                        want(1)?;
                        match data[0] {
                            0 => list.clear(),
                            1 if list.len() <= 1 => list.resize(1, pdo),
                            _ => return Err(abort::RANGE),
                        }
                    }
                    1 => {
                        want(2)?;
                        if u16::from_le_bytes([data[0], data[1]]) != pdo {
                            return Err(abort::RANGE);
                        }
                        // Sub 1 is stored; sub 0 decides whether it counts.
                    }
                    _ => return Err(abort::NO_SUBINDEX),
                }
                Ok(())
            }
            RXPDO | TXPDO => {
                // The mapping is fixed: rewriting it with what it already holds is accepted
                // (masters often do), anything else is refused.
                let m: &[u32] = if index == RXPDO { &RxPdo::MAPPING } else { &TxPdo::MAPPING };
                let same = match sub {
                    0 => data.len() == 1 && (data[0] == 0 || data[0] as usize == m.len()),
                    s if (s as usize) <= m.len() => {
                        data.len() == 4 && u32::from_le_bytes(data.try_into().unwrap_or_default()) == m[s as usize - 1]
                    }
                    _ => return Err(abort::NO_SUBINDEX),
                };
                if same { Ok(()) } else { Err(abort::READ_ONLY) }
            }
            FOLLOWING_ERROR_WINDOW if sub == 0 => {
                want(4)?;
                drive.following_window = u32::from_le_bytes(data.try_into().unwrap_or_default());
                Ok(())
            }
            MODES_OF_OPERATION if sub == 0 => {
                want(1)?;
                drive.set_mode(data[0] as i8);
                Ok(())
            }
            DEVICE_TYPE | 0x1018 | SM_COMM_TYPE | STATUSWORD | MODES_DISPLAY | POSITION_ACTUAL | VELOCITY_ACTUAL
            | FOLLOWING_ERROR | ERROR_CODE => Err(abort::READ_ONLY),
            _ => Err(abort::NO_OBJECT),
        }
    }

    /// Answers one CoE request (the mailbox payload after the 6-byte mailbox header); returns
    /// the CoE response payload.
    pub fn handle(&mut self, drive: &mut Drive, req: &[u8], preop: bool) -> Vec<u8> {
        if req.len() < 10 || u16::from_le_bytes([req[0], req[1]]) >> 12 != SDO_REQUEST {
            return sdo_abort(0, 0, abort::COMMAND);
        }
        let cmd = req[2];
        let index = u16::from_le_bytes([req[3], req[4]]);
        let sub = req[5];
        if cmd & 0x10 != 0 {
            return sdo_abort(index, sub, abort::COMPLETE_ACCESS);
        }
        match cmd >> 5 {
            // Upload (read) request.
            2 => match self.read(drive, index, sub) {
                Ok(v) if v.len() <= 4 => {
                    let mut r = sdo_header(0x43 | ((4 - v.len() as u8) << 2), index, sub);
                    let mut d = [0u8; 4];
                    d[..v.len()].copy_from_slice(&v);
                    r.extend_from_slice(&d);
                    r
                }
                Ok(v) => {
                    let mut r = sdo_header(0x41, index, sub);
                    r.extend_from_slice(&(v.len() as u32).to_le_bytes());
                    r.extend_from_slice(&v);
                    r
                }
                Err(code) => sdo_abort(index, sub, code),
            },
            // Download (write) request.
            1 => {
                let data: &[u8] = if cmd & 0x02 != 0 {
                    let n = if cmd & 0x01 != 0 { 4 - ((cmd >> 2) & 3) as usize } else { 4 };
                    &req[6..6 + n]
                } else {
                    let n = u32::from_le_bytes([req[6], req[7], req[8], req[9]]) as usize;
                    match req.get(10..10 + n) {
                        Some(d) => d,
                        None => return sdo_abort(index, sub, abort::LENGTH),
                    }
                };
                match self.write(drive, index, sub, data, preop) {
                    Ok(()) => {
                        let mut r = sdo_header(0x60, index, sub);
                        r.extend_from_slice(&[0; 4]);
                        r
                    }
                    Err(code) => sdo_abort(index, sub, code),
                }
            }
            _ => sdo_abort(index, sub, abort::COMMAND),
        }
    }
}

fn sdo_header(cmd: u8, index: u16, sub: u8) -> Vec<u8> {
    let mut r = (SDO_RESPONSE << 12).to_le_bytes().to_vec();
    r.push(cmd);
    r.extend_from_slice(&index.to_le_bytes());
    r.push(sub);
    r
}

fn sdo_abort(index: u16, sub: u8, code: u32) -> Vec<u8> {
    let mut r = (SDO_REQUEST << 12).to_le_bytes().to_vec();
    r.push(0x80);
    r.extend_from_slice(&index.to_le_bytes());
    r.push(sub);
    r.extend_from_slice(&code.to_le_bytes());
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(cmd: u8, index: u16, sub: u8, data: [u8; 4]) -> Vec<u8> {
        let mut r = (SDO_REQUEST << 12).to_le_bytes().to_vec();
        r.push(cmd);
        r.extend_from_slice(&index.to_le_bytes());
        r.push(sub);
        r.extend_from_slice(&data);
        r
    }

    fn dict() -> (Dictionary, Drive) {
        (Dictionary::new(Identity { vendor: 1, product: 2, revision: 3, serial: 4 }), Drive::new(0, 0.002, 100_000))
    }

    #[test]
    fn uploads_expedited_with_the_size_of_the_object() {
        let (mut d, mut drive) = dict();
        let r = d.handle(&mut drive, &request(0x40, 0x1C12, 0, [0; 4]), true);
        assert_eq!(r[2], 0x4F, "1 byte");
        assert_eq!(r[6], 1);
        let r = d.handle(&mut drive, &request(0x40, 0x1C12, 1, [0; 4]), true);
        assert_eq!((r[2], u16::from_le_bytes([r[6], r[7]])), (0x4B, 0x1600));
        let r = d.handle(&mut drive, &request(0x40, 0x1A00, 3, [0; 4]), true);
        assert_eq!((r[2], u32::from_le_bytes(r[6..10].try_into().unwrap())), (0x43, 0x6064_0020));
    }

    #[test]
    fn assignment_changes_only_in_preop_and_only_to_what_exists() {
        let (mut d, mut drive) = dict();
        let r = d.handle(&mut drive, &request(0x2F, 0x1C12, 0, [0, 0, 0, 0]), true);
        assert_eq!(r[2], 0x60);
        assert_eq!(d.output_bytes(), 0);
        let r = d.handle(&mut drive, &request(0x2B, 0x1C12, 1, [0x00, 0x16, 0, 0]), true);
        assert_eq!(r[2], 0x60);
        d.handle(&mut drive, &request(0x2F, 0x1C12, 0, [1, 0, 0, 0]), true);
        assert_eq!(d.output_bytes(), RxPdo::SIZE);
        let r = d.handle(&mut drive, &request(0x2B, 0x1C12, 1, [0x01, 0x16, 0, 0]), true);
        assert_eq!((r[2], u32::from_le_bytes(r[6..10].try_into().unwrap())), (0x80, abort::RANGE));
        let r = d.handle(&mut drive, &request(0x2F, 0x1C13, 0, [0, 0, 0, 0]), false);
        assert_eq!(u32::from_le_bytes(r[6..10].try_into().unwrap()), abort::STATE);
        assert_eq!(d.input_bytes(), TxPdo::SIZE);
        let r = d.handle(&mut drive, &request(0x40, 0x2000, 0, [0; 4]), true);
        assert_eq!(u32::from_le_bytes(r[6..10].try_into().unwrap()), abort::NO_OBJECT);
    }
}

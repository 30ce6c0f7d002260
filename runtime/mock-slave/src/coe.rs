//! CANopen over EtherCAT: the SDO server behind the mailbox and the object dictionary behind
//! it. Expedited and normal (unsegmented) upload and download of identification, the PDO
//! mapping and assignment (configurable or fixed as the drive's profile says, remapping the
//! process data as a drive's firmware does) and the drive parameters; anything else gets the
//! SDO abort code a real drive would send.

use crate::drive::Drive;
use crate::profile::{Profile, Spec};
use crate::sii::Identity;
use cia402::RxPdo;
use cia402::objects::*;

/// SDO abort codes (CiA 301), as the master reads them.
pub use ecat::abort;

/// CoE services (upper 4 bits of the CoE header).
const SDO_REQUEST: u16 = 2;
const SDO_RESPONSE: u16 = 3;
/// Entries a mapping object holds at most.
const MAX_ENTRIES: usize = 8;
/// Abort code: subindex 0 must be 0 before the other subindices are written.
const SUB0_FIRST: u32 = 0x0601_0003;
/// Abort code: general parameter incompatibility (an entry of the wrong length).
const INCOMPATIBLE: u32 = 0x0604_0043;

/// One mapping (0x16xx/0x1Axx) or assignment (0x1C12/0x1C13) object: its subs and its count.
#[derive(Clone, Debug)]
struct List {
    index: u16,
    subs: [u32; MAX_ENTRIES],
    count: u8,
}

impl List {
    fn new(index: u16, values: &[u32]) -> Self {
        let mut subs = [0; MAX_ENTRIES];
        subs[..values.len()].copy_from_slice(values);
        Self { index, subs, count: values.len() as u8 }
    }

    fn values(&self) -> &[u32] {
        &self.subs[..self.count as usize]
    }
}

/// A drive's object dictionary: its identity, its PDO mapping and assignment (as its profile
/// ships them, writable where the profile allows), the parameters the master sets, and the
/// drive's live values behind the process data.
#[derive(Clone, Debug)]
pub struct Dictionary {
    identity: Identity,
    profile: Profile,
    rx_pdos: Vec<List>,
    tx_pdos: Vec<List>,
    rx_assign: List,
    tx_assign: List,
    /// Values of the parameters and of the RxPDO objects (the last written), by object.
    params: Vec<((u16, u8), u32)>,
}

/// The entries of the PDOs `assign` lists, in order.
fn assigned<'a>(assign: &'a List, pdos: &'a [List]) -> impl Iterator<Item = u32> + 'a {
    assign
        .values()
        .iter()
        .filter_map(move |i| pdos.iter().find(|p| p.index as u32 == *i))
        .flat_map(|p| p.values().iter().copied())
}

/// Sets parameter (index, sub) in `params`; false when the drive has none such.
fn set(params: &mut [((u16, u8), u32)], index: u16, sub: u8, value: u32) -> bool {
    match params.iter_mut().find(|(k, _)| *k == (index, sub)) {
        Some((_, v)) => {
            *v = value;
            true
        }
        None => false,
    }
}

/// Bit length of the non-mapping objects the drives hold (0 when there is none).
fn object_bits(index: u16, sub: u8) -> u8 {
    match (index, sub) {
        (INTERPOLATION_PERIOD, 0) | (INTERPOLATION_PERIOD, 1) | (INTERPOLATION_PERIOD, 2) => 8,
        (i, 0) => cia402::objects::bits(i).unwrap_or(0),
        _ => 0,
    }
}

impl Dictionary {
    /// The dictionary of a drive with this identity and spec, as shipped.
    pub fn new(identity: Identity, spec: &Spec) -> Self {
        let (rx, tx) = &spec.pdos;
        let lists = |l: &[(u16, Vec<u32>)]| l.iter().map(|(i, e)| List::new(*i, e)).collect::<Vec<_>>();
        let assign = |l: &[u16]| l.iter().map(|&i| i as u32).collect::<Vec<_>>();
        let params = vec![
            ((CONTROLWORD, 0), 0),
            ((MODES_OF_OPERATION, 0), 0),
            ((TARGET_POSITION, 0), 0),
            ((TARGET_VELOCITY, 0), 0),
            ((0x60B1, 0), 0),
            ((0x60B2, 0), 0),
            ((QUICK_STOP_OPTION, 0), 2),
            ((MAX_PROFILE_VELOCITY, 0), 0x7FFF_FFFF),
            ((INTERPOLATION_PERIOD, 0), 2),
            ((INTERPOLATION_PERIOD, 1), 1),
            ((INTERPOLATION_PERIOD, 2), (-3i8) as u8 as u32),
        ];
        Self {
            identity,
            profile: spec.profile,
            rx_assign: List::new(SM2_ASSIGN, &assign(&spec.assigned.0)),
            tx_assign: List::new(SM3_ASSIGN, &assign(&spec.assigned.1)),
            rx_pdos: lists(rx),
            tx_pdos: lists(tx),
            params,
        }
    }

    fn param(&self, index: u16, sub: u8) -> Option<u32> {
        self.params.iter().find(|(k, _)| *k == (index, sub)).map(|(_, v)| *v)
    }

    fn set_param(&mut self, index: u16, sub: u8, value: u32) -> bool {
        set(&mut self.params, index, sub, value)
    }

    /// The mapping entries assigned to SM2 (`rx`) or SM3, in order.
    fn assigned(&self, rx: bool) -> impl Iterator<Item = u32> + '_ {
        if rx { assigned(&self.rx_assign, &self.rx_pdos) } else { assigned(&self.tx_assign, &self.tx_pdos) }
    }

    fn bits(&self, rx: bool) -> usize {
        self.assigned(rx).map(|e| (e & 0xFF) as usize).sum()
    }

    /// Bytes of outputs (SM2) the present mapping fills.
    pub fn output_bytes(&self) -> usize {
        self.bits(true).div_ceil(8)
    }

    /// Bytes of inputs (SM3) the present mapping fills.
    pub fn input_bytes(&self) -> usize {
        self.bits(false).div_ceil(8)
    }

    /// Takes the outputs the master wrote apart by the present mapping (the objects keep
    /// their values until the next write) and returns what the drive is to follow.
    pub fn outputs(&mut self, b: &[u8]) -> RxPdo {
        let mut at = 0usize;
        let Self { rx_assign, rx_pdos, params, .. } = self;
        for e in assigned(rx_assign, rx_pdos) {
            let bits = (e & 0xFF) as usize;
            let mut v = 0u32;
            for k in 0..bits.min(32) {
                let bit = at + k;
                if b.get(bit / 8).is_some_and(|x| x >> (bit % 8) & 1 == 1) {
                    v |= 1 << k;
                }
            }
            set(params, (e >> 16) as u16, (e >> 8) as u8, v);
            at += bits;
        }
        let p = |i: u16| self.param(i, 0).unwrap_or(0);
        RxPdo {
            controlword: p(CONTROLWORD) as u16,
            mode: p(MODES_OF_OPERATION) as u8 as i8,
            target_position: p(TARGET_POSITION) as i32,
            target_velocity: p(TARGET_VELOCITY) as i32,
        }
    }

    /// Fills the inputs by the present mapping with what the drive reports.
    pub fn inputs(&self, drive: &Drive, b: &mut [u8]) {
        let mut at = 0usize;
        for e in self.assigned(false) {
            let bits = (e & 0xFF) as usize;
            let v = self.live(drive, (e >> 16) as u16, (e >> 8) as u8).unwrap_or(0);
            for k in 0..bits.min(32) {
                let bit = at + k;
                if let Some(x) = b.get_mut(bit / 8) {
                    *x = (*x & !(1 << (bit % 8))) | (((v >> k) & 1) as u8) << (bit % 8);
                }
            }
            at += bits;
        }
    }

    /// The value of a drive object (live or parameter), if the drive has it.
    fn live(&self, drive: &Drive, index: u16, sub: u8) -> Option<u32> {
        if !self.profile.has_object(index) {
            return None;
        }
        let tx = drive.tx();
        match (index, sub) {
            (STATUSWORD, 0) => Some(tx.statusword as u32),
            (MODES_DISPLAY, 0) => Some(tx.mode as u8 as u32),
            (POSITION_ACTUAL, 0) => Some(tx.position as u32),
            (VELOCITY_ACTUAL, 0) => Some(tx.velocity as u32),
            (FOLLOWING_ERROR, 0) => Some(tx.following_error as u32),
            (ERROR_CODE, 0) => Some(tx.error_code as u32),
            (0x6077, 0) => Some(0),
            (FOLLOWING_ERROR_WINDOW, 0) => Some(drive.following_window),
            _ => self.param(index, sub),
        }
    }

    fn lists(&mut self, index: u16) -> Option<(&mut List, bool)> {
        match index {
            SM2_ASSIGN => Some((&mut self.rx_assign, true)),
            SM3_ASSIGN => Some((&mut self.tx_assign, false)),
            _ => {
                let rx = index & 0xFF00 == RXPDO;
                let pdos = if rx { &mut self.rx_pdos } else { &mut self.tx_pdos };
                pdos.iter_mut().find(|p| p.index == index).map(|p| (p, rx))
            }
        }
    }

    /// Value of (index, sub) as little-endian bytes.
    fn read(&mut self, drive: &Drive, index: u16, sub: u8) -> Result<Vec<u8>, u32> {
        let id = self.identity;
        let sized = |v: u32, bits: u8| Ok(v.to_le_bytes()[..(bits as usize).div_ceil(8)].to_vec());
        if let Some((list, _)) = self.lists(index) {
            let item_bits = if matches!(index, SM2_ASSIGN | SM3_ASSIGN) { 16 } else { 32 };
            return match sub {
                0 => sized(list.count as u32, 8),
                s if (s as usize) <= MAX_ENTRIES => sized(list.subs[s as usize - 1], item_bits),
                _ => Err(abort::NO_SUBINDEX),
            };
        }
        match (index, sub) {
            (DEVICE_TYPE, 0) => sized(DEVICE_TYPE_SERVO, 32),
            (0x1018, 0) => sized(4, 8),
            (0x1018, 1..=4) => sized([id.vendor, id.product, id.revision, id.serial][sub as usize - 1], 32),
            (SM_COMM_TYPE, 0) => sized(4, 8),
            // SM0 mailbox out, SM1 mailbox in, SM2 outputs, SM3 inputs.
            (SM_COMM_TYPE, 1..=4) => sized(sub as u32, 8),
            (0x1018 | SM_COMM_TYPE | DEVICE_TYPE, _) => Err(abort::NO_SUBINDEX),
            _ => match self.live(drive, index, sub) {
                Some(v) => sized(v, object_bits(index, sub)),
                None if self.profile.has_object(index) && object_bits(index, 0) != 0 => Err(abort::NO_SUBINDEX),
                None => Err(abort::NO_OBJECT),
            },
        }
    }

    /// Writes a mapping or assignment sub the way a configurable drive's firmware checks it.
    fn write_list(&mut self, index: u16, sub: u8, value: u32, preop: bool) -> Result<(), u32> {
        let profile = self.profile;
        let is_assign = matches!(index, SM2_ASSIGN | SM3_ASSIGN);
        let pdo_exists = |me: &Self, rx: bool, pdo: u32| {
            (if rx { &me.rx_pdos } else { &me.tx_pdos }).iter().any(|p| p.index as u32 == pdo)
        };
        let (count, current, rx) = {
            let (list, rx) = self.lists(index).ok_or(abort::NO_OBJECT)?;
            (list.count, list.subs.get(sub.wrapping_sub(1) as usize).copied(), rx)
        };
        if (sub as usize) > MAX_ENTRIES {
            return Err(abort::NO_SUBINDEX);
        }
        let fixed = match profile {
            Profile::Fixed => true,
            // ravs's drive: its assignment may change, its mapping is fixed.
            Profile::Ravs => !is_assign,
            _ => !profile.configurable(),
        };
        if fixed {
            // Rewriting what it holds is accepted (masters often do), anything else refused.
            let same = if sub == 0 { value == 0 || value == count as u32 } else { current == Some(value) };
            return if same && profile != Profile::Fixed { Ok(()) } else { Err(abort::READ_ONLY) };
        }
        if !preop {
            return Err(abort::STATE);
        }
        if sub == 0 {
            let n = value as usize;
            let list = self.lists(index).map(|(l, _)| l.clone()).ok_or(abort::NO_OBJECT)?;
            if n > MAX_ENTRIES || list.subs[..n].iter().any(|v| !is_assign && *v == 0) {
                return Err(abort::RANGE);
            }
            if is_assign && list.subs[..n].iter().any(|p| !pdo_exists(self, rx, *p)) {
                return Err(abort::RANGE);
            }
            let before = self.lists(index).map(|(l, _)| l.count).unwrap_or(0);
            if let Some((l, _)) = self.lists(index) {
                l.count = value as u8;
            }
            if self.bits(rx) > 8 * Profile::SM_MAX {
                if let Some((l, _)) = self.lists(index) {
                    l.count = before;
                }
                return Err(abort::PDO_LENGTH);
            }
            return Ok(());
        }
        if count != 0 {
            return Err(SUB0_FIRST);
        }
        if is_assign {
            if !pdo_exists(self, rx, value) {
                return Err(abort::RANGE);
            }
        } else {
            let (object, bits) = ((value >> 16) as u16, value as u8);
            if object != 0 {
                if !profile.has_object(object) {
                    return Err(abort::NO_OBJECT);
                }
                if !profile.mappable(object, rx) {
                    return Err(abort::NOT_MAPPABLE);
                }
                if object_bits(object, (value >> 8) as u8) != bits {
                    return Err(INCOMPATIBLE);
                }
            }
        }
        if let Some((l, _)) = self.lists(index) {
            l.subs[sub as usize - 1] = value;
        }
        Ok(())
    }

    /// Writes (index, sub); `preop` says whether the slave is in PRE-OP (mappings and
    /// assignments may only change there).
    fn write(&mut self, drive: &mut Drive, index: u16, sub: u8, data: &[u8], preop: bool) -> Result<(), u32> {
        let mut raw = [0u8; 4];
        raw[..data.len().min(4)].copy_from_slice(&data[..data.len().min(4)]);
        let value = u32::from_le_bytes(raw);
        if self.lists(index).is_some() {
            let item = if sub == 0 {
                1
            } else if matches!(index, SM2_ASSIGN | SM3_ASSIGN) {
                2
            } else {
                4
            };
            if data.len() != item {
                return Err(abort::LENGTH);
            }
            return self.write_list(index, sub, value, preop);
        }
        if matches!(index, DEVICE_TYPE | 0x1018 | SM_COMM_TYPE) {
            return Err(abort::READ_ONLY);
        }
        if !(self.profile.has_object(index) && object_bits(index, 0) != 0) {
            return Err(abort::NO_OBJECT);
        }
        let bits = object_bits(index, sub);
        if bits == 0 {
            return Err(abort::NO_SUBINDEX);
        }
        if data.len() != (bits as usize).div_ceil(8) {
            return Err(abort::LENGTH);
        }
        match index {
            FOLLOWING_ERROR_WINDOW => drive.following_window = value,
            MODES_OF_OPERATION => {
                drive.set_mode(value as u8 as i8);
                self.set_param(index, sub, value);
            }
            _ => {
                if !self.set_param(index, sub, value) {
                    return Err(abort::READ_ONLY);
                }
            }
        }
        Ok(())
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
            return sdo_abort(index, sub, abort::UNSUPPORTED_ACCESS);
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

    fn dict(profile: Profile) -> (Dictionary, Drive) {
        (
            Dictionary::new(Identity { vendor: 1, product: 2, revision: 3, serial: 4 }, &Spec::from(profile)),
            Drive::new(0, 0.002, 100_000),
        )
    }

    /// Writes `value` of `len` bytes (expedited); returns the abort code, 0 when accepted.
    fn write(d: &mut Dictionary, drive: &mut Drive, index: u16, sub: u8, value: u32, len: u8) -> u32 {
        let cmd = 0x23 | ((4 - len) << 2);
        let r = d.handle(drive, &request(cmd, index, sub, value.to_le_bytes()), true);
        if r[2] == 0x60 { 0 } else { u32::from_le_bytes(r[6..10].try_into().unwrap()) }
    }

    #[test]
    fn uploads_expedited_with_the_size_of_the_object() {
        let (mut d, mut drive) = dict(Profile::Ravs);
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
        let (mut d, mut drive) = dict(Profile::Ravs);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 0, 0, 1), 0);
        assert_eq!(d.output_bytes(), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 1, 0x1601, 2), abort::RANGE);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 1, 0x1600, 2), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 0, 1, 1), 0);
        assert_eq!(d.output_bytes(), RxPdo::SIZE);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 1, 0x1600, 2), SUB0_FIRST);
        let r = d.handle(&mut drive, &request(0x2F, 0x1C13, 0, [0, 0, 0, 0]), false);
        assert_eq!(u32::from_le_bytes(r[6..10].try_into().unwrap()), abort::STATE);
        assert_eq!(d.input_bytes(), cia402::TxPdo::SIZE);
        let r = d.handle(&mut drive, &request(0x40, 0x2000, 0, [0; 4]), true);
        assert_eq!(u32::from_le_bytes(r[6..10].try_into().unwrap()), abort::NO_OBJECT);
        assert_eq!(write(&mut d, &mut drive, 0x2000, 0, 1, 1), abort::NO_OBJECT);
        assert_eq!(write(&mut d, &mut drive, 0x1018, 1, 1, 4), abort::READ_ONLY);
        assert_eq!(write(&mut d, &mut drive, 0x1A00, 1, 0x6041_0010, 4), 0, "a rewrite of what it holds");
        assert_eq!(write(&mut d, &mut drive, 0x1A00, 1, 0x6064_0020, 4), abort::READ_ONLY);
    }

    #[test]
    fn a_configurable_drive_remaps_its_process_data() {
        let (mut d, mut drive) = dict(Profile::DriveB);
        assert_eq!((d.output_bytes(), d.input_bytes()), (11, 11));
        // TxPDO 0x1A01: position then statusword; assigned alone.
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 1, 0x6064_0020, 4), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 2, 0x6041_0010, 4), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 0, 2, 1), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 0, 0, 1), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 1, 0x1A01, 2), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 0, 1, 1), 0);
        assert_eq!(d.input_bytes(), 6);
        let drive = Drive::new(-2, 0.002, 1000);
        let mut b = [0u8; 6];
        d.inputs(&drive, &mut b);
        assert_eq!(&b[..4], &(-2i32).to_le_bytes());
        assert_eq!(u16::from_le_bytes([b[4], b[5]]) & 0x4F, 0, "not ready to switch on");
        // Outputs by the shipped 0x1600: controlword, target position, target velocity, mode.
        let rx = d.outputs(&[0x0F, 0, 0x10, 0, 0, 0, 0, 0, 0, 0, 8]);
        assert_eq!((rx.controlword, rx.target_position, rx.mode), (0x0F, 16, 8));
        let mut drive = drive;
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 1, 0x6064_0020, 4), SUB0_FIRST, "count first");
        assert_eq!(write(&mut d, &mut drive, 0x1A02, 1, 0x6064_0010, 4), INCOMPATIBLE);
        assert_eq!(write(&mut d, &mut drive, 0x1A02, 1, 0x6040_0010, 4), abort::NOT_MAPPABLE);
    }

    #[test]
    fn fixed_and_minimal_drives_refuse_as_real_ones_do() {
        let (mut d, mut drive) = dict(Profile::Fixed);
        assert_eq!(write(&mut d, &mut drive, 0x1C12, 0, 0, 1), abort::READ_ONLY);
        assert_eq!(write(&mut d, &mut drive, 0x1600, 0, 0, 1), abort::READ_ONLY);
        assert_eq!((d.output_bytes(), d.input_bytes()), (6, 8));
        assert_eq!(write(&mut d, &mut drive, MODES_OF_OPERATION, 0, 8, 1), 0, "its mode comes over SDO");
        assert_eq!(d.outputs(&[0; 6]).mode, 8);
        let (mut d, mut drive) = dict(Profile::Minimal);
        let r = d.handle(&mut drive, &request(0x40, FOLLOWING_ERROR, 0, [0; 4]), true);
        assert_eq!(u32::from_le_bytes(r[6..10].try_into().unwrap()), abort::NO_OBJECT);
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 1, 0x603F_0010, 4), abort::NO_OBJECT);
        for k in 1..=8 {
            assert_eq!(write(&mut d, &mut drive, 0x1A01, k, 0x6064_0020, 4), 0);
        }
        assert_eq!(write(&mut d, &mut drive, 0x1A01, 0, 8, 1), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 0, 0, 1), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 1, 0x1A00, 2), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 2, 0x1A01, 2), 0);
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 0, 2, 1), abort::PDO_LENGTH, "43 bytes, the SM takes 24");
        assert_eq!(write(&mut d, &mut drive, 0x1C13, 0, 1, 1), 0);
    }
}

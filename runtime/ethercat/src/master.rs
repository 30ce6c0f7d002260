//! A safe wrapper over SOEM's context (`ecx_*`) API: one [`Master`] owns one context and
//! every buffer SOEM's context points at, so several masters can live in one process and
//! nothing is global.

use crate::error::BusError;
use cia402::mapping::Layout;
use ethercat_soem_sys as sys;
use std::ffi::{CStr, CString, c_int, c_void};
use std::mem::MaybeUninit;

/// Slaves SOEM may find (its compile-time EC_MAXSLAVE: it indexes that far whatever the
/// context says).
const MAX_SLAVES: usize = 200;
const MAX_GROUPS: usize = 2;
const EEP_BUF: usize = 128 << 5;
const EEP_MAP: usize = 128;
/// SOEM's mailbox receive timeout for SDOs, µs.
const SDO_TIMEOUT_US: c_int = 700_000;
/// How long an exchange polls for its frame before it sleeps until the frame or the timeout.
const SPIN: std::time::Duration = std::time::Duration::from_micros(150);
/// Bytes of process image ravs reserves (six drives of the standard mapping need 6 x 28).
const IOMAP: usize = 4096;
/// The SII's CoE details bit for complete access (ETG.2010 general category).
const COE_COMPLETE_ACCESS: u8 = 0x20;

pub use ecat::al::{AlState, state_text as al_state_text};

/// What a scan finds about one slave.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlaveInfo {
    /// Position on the bus, from 1.
    pub position: usize,
    /// Name from its SII.
    pub name: String,
    /// Vendor ID.
    pub vendor: u32,
    /// Product code.
    pub product: u32,
    /// Revision.
    pub revision: u32,
    /// Configured station address.
    pub station: u16,
    /// AL status as read (state bits and error flag).
    pub state: u16,
    /// AL status code.
    pub al_code: u16,
    /// Supports distributed clocks.
    pub dc: bool,
    /// Output bytes mapped (0 before configuration).
    pub output_bytes: usize,
    /// Input bytes mapped (0 before configuration).
    pub input_bytes: usize,
    /// Mailbox size, bytes (0: no mailbox, as a coupler or a simple I/O terminal).
    pub mailbox: usize,
    /// Mailbox protocols from its SII (bit 2: CoE, 3: FoE, 4: SoE, 1: EoE).
    pub protocols: u16,
    /// CoE details from its SII (bit 0: SDO, 1: SDO information, 2: PDO assign, 3: PDO
    /// configuration, 5: complete access), as SOEM will use them.
    pub coe_details: u8,
}

impl SlaveInfo {
    /// The mailbox protocols it offers, in words ("CoE, FoE"; "none" without a mailbox).
    pub fn protocol_names(&self) -> String {
        let names: Vec<&str> = [(1, "EoE"), (2, "CoE"), (3, "FoE"), (4, "SoE"), (5, "VoE")]
            .iter()
            .filter(|(bit, _)| self.protocols & (1 << bit) != 0)
            .map(|(_, n)| *n)
            .collect();
        if self.mailbox == 0 || names.is_empty() { "none".into() } else { names.join(", ") }
    }

    /// Whether it speaks CoE (has SDOs and a CoE mapping).
    pub fn coe(&self) -> bool {
        self.mailbox > 0 && self.protocols & 0x04 != 0
    }
}

/// Everything a SOEM context points at, in one allocation that never moves.
#[repr(C)]
struct Storage {
    context: sys::ecx_contextt,
    port: sys::ecx_portt,
    slaves: [sys::ec_slavet; MAX_SLAVES],
    slave_count: c_int,
    groups: [sys::ec_groupt; MAX_GROUPS],
    esibuf: [u8; EEP_BUF],
    esimap: [u32; EEP_MAP],
    elist: sys::ec_eringt,
    idxstack: sys::ec_idxstackT,
    ecaterror: sys::boolean,
    dc_time: i64,
    sm_commtype: sys::ec_SMcommtypet,
    pdo_assign: sys::ec_PDOassignt,
    pdo_desc: sys::ec_PDOdesct,
    eep_sm: sys::ec_eepromSMt,
    eep_fmmu: sys::ec_eepromFMMUt,
    iomap: [u8; IOMAP],
}

/// An EtherCAT master on one interface.
pub struct Master {
    s: Box<Storage>,
    interface: String,
    expected_wkc: i32,
    /// Each drive's process-data layout (by position; none for other slaves), from the last
    /// configuration.
    layouts: Vec<Option<Layout>>,
}

// SAFETY: the context and its buffers belong to this value alone; SOEM keeps no thread-local
// state for the context API, so moving the master to another thread is sound. It is not Sync.
unsafe impl Send for Master {}

impl Master {
    /// Opens `interface` (a raw socket; needs CAP_NET_RAW).
    pub fn open(interface: &str) -> Result<Self, BusError> {
        let name = CString::new(interface)
            .map_err(|_| BusError::Open { interface: interface.into(), why: "name contains NUL".into() })?;
        if if_index(&name) == 0 {
            return Err(BusError::Open {
                interface: interface.into(),
                why: "no such network interface (for the mock bus: `ravs bus up`)".into(),
            });
        }
        // SAFETY: Storage is plain C data for which all-zero bytes are valid (null pointers,
        // None hooks, zero counts), as SOEM's own static contexts start.
        let mut s: Box<Storage> = unsafe { Box::<Storage>::new_zeroed().assume_init() };
        let p: *mut Storage = &mut *s;
        // SAFETY: the pointers go to fields of the boxed storage, which outlives the context.
        unsafe {
            let c = &mut (*p).context;
            c.port = &mut (*p).port;
            c.slavelist = (*p).slaves.as_mut_ptr();
            c.slavecount = &mut (*p).slave_count;
            c.maxslave = MAX_SLAVES as c_int;
            c.grouplist = (*p).groups.as_mut_ptr();
            c.maxgroup = MAX_GROUPS as c_int;
            c.esibuf = (*p).esibuf.as_mut_ptr();
            c.esimap = (*p).esimap.as_mut_ptr();
            c.elist = &mut (*p).elist;
            c.idxstack = &mut (*p).idxstack;
            c.ecaterror = &mut (*p).ecaterror;
            c.DCtime = &mut (*p).dc_time;
            c.SMcommtype = &mut (*p).sm_commtype;
            c.PDOassign = &mut (*p).pdo_assign;
            c.PDOdesc = &mut (*p).pdo_desc;
            c.eepSM = &mut (*p).eep_sm;
            c.eepFMMU = &mut (*p).eep_fmmu;
            // ravs steps the states itself, so each step is checked and reported.
            c.manualstatechange = 1;
            c.userdata = p as *mut c_void;
            if sys::ecx_init(c, name.as_ptr()) <= 0 {
                return Err(BusError::Open { interface: interface.into(), why: "SOEM could not open a raw socket on it (needs CAP_NET_RAW: run as root or grant the capability)".into() });
            }
        }
        let mut master = Self { s, interface: interface.into(), expected_wkc: 0, layouts: Vec::new() };
        master.poll_socket().map_err(|why| BusError::Open { interface: interface.into(), why })?;
        Ok(master)
    }

    /// SOEM's socket as SOEM stores it: the first field of its port (`stack.sock`) points at
    /// the descriptor (set by `ecx_setupnic`; bindgen sees the port as an opaque blob).
    fn socket(&self) -> c_int {
        // SAFETY: ecx_init succeeded, so stack.sock points at the port's own sockhandle.
        unsafe {
            let sock = *(&self.s.port as *const sys::ecx_portt as *const *const c_int);
            if sock.is_null() { -1 } else { *sock }
        }
    }

    /// Makes SOEM's receives return at once instead of sleeping in the kernel. SOEM sets
    /// SO_RCVTIMEO to 1 µs, which the kernel rounds up to a jiffy (4 ms at HZ=250): a lost
    /// frame then stalls the cycle for four cycles. Non-blocking, every wait is SOEM's own µs
    /// timer, and the cyclic exchange waits for its frame itself ([`Master::exchange`]).
    fn poll_socket(&mut self) -> Result<(), String> {
        let fd = self.socket();
        let (mut domain, mut kind) = (0 as c_int, 0 as c_int);
        let mut len = std::mem::size_of::<c_int>() as libc::socklen_t;
        // SAFETY: getsockopt and fcntl on a descriptor, with valid out-pointers; a wrong
        // descriptor fails the checks instead of touching anything.
        unsafe {
            if fd < 0
                || libc::getsockopt(
                    fd,
                    libc::SOL_SOCKET,
                    libc::SO_DOMAIN,
                    &mut domain as *mut c_int as *mut c_void,
                    &mut len,
                ) != 0
                || libc::getsockopt(
                    fd,
                    libc::SOL_SOCKET,
                    libc::SO_TYPE,
                    &mut kind as *mut c_int as *mut c_void,
                    &mut len,
                ) != 0
                || domain != libc::AF_PACKET
                || kind != libc::SOCK_RAW
            {
                return Err(format!(
                    "SOEM's port holds no raw packet socket (descriptor {fd}): the ethercat-soem-sys layout changed"
                ));
            }
            let flags = libc::fcntl(fd, libc::F_GETFL);
            if flags < 0 || libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) != 0 {
                return Err(format!("cannot make SOEM's socket non-blocking: {}", std::io::Error::last_os_error()));
            }
        }
        Ok(())
    }

    /// The interface.
    pub fn interface(&self) -> &str {
        &self.interface
    }

    fn ctx(&mut self) -> *mut sys::ecx_contextt {
        &mut self.s.context
    }

    /// Number of slaves found by the last scan.
    pub fn slave_count(&self) -> usize {
        self.s.slave_count.max(0) as usize
    }

    /// Finds the slaves and reads their SII (they end in INIT); returns what was found.
    pub fn scan(&mut self) -> Result<Vec<SlaveInfo>, BusError> {
        self.expected_wkc = 0;
        // SAFETY: the context is fully set up.
        let found = unsafe { sys::ecx_config_init(self.ctx(), 0) };
        if found <= 0 {
            return Err(BusError::NoSlaves { interface: self.interface.clone() });
        }
        self.read_states();
        Ok(self.slaves())
    }

    /// What the master knows about each slave.
    pub fn slaves(&self) -> Vec<SlaveInfo> {
        (1..=self.slave_count()).map(|i| self.slave(i)).collect()
    }

    /// What the master knows about the slave at position `i` (from 1, at most
    /// [`Master::slave_count`]).
    pub fn slave(&self, i: usize) -> SlaveInfo {
        let sl = &self.s.slaves[i];
        // SAFETY: SOEM writes a NUL-terminated name of at most EC_MAXNAME bytes.
        let name = unsafe { CStr::from_ptr(sl.name.as_ptr()) }.to_string_lossy().into_owned();
        SlaveInfo {
            position: i,
            name,
            vendor: sl.eep_man,
            product: sl.eep_id,
            revision: sl.eep_rev,
            station: sl.configadr,
            state: sl.state,
            al_code: sl.ALstatuscode,
            dc: sl.hasdc != 0,
            output_bytes: sl.Obytes as usize,
            input_bytes: sl.Ibytes as usize,
            mailbox: sl.mbx_l as usize,
            protocols: sl.mbx_proto,
            coe_details: sl.CoEdetails,
        }
    }

    /// Reads every slave's AL status into the slave list. A read that no slave answered is
    /// made again, up to three times: SOEM reads a lost reply as state 0 on every slave, and
    /// the fault report would name slave 1 as the one missing.
    pub fn read_states(&mut self) {
        for _ in 0..3 {
            // SAFETY: the context is set up; SOEM fills the slave list.
            unsafe { sys::ecx_readstate(self.ctx()) };
            if (1..=self.slave_count()).any(|i| self.s.slaves[i].state != 0) {
                return;
            }
        }
    }

    /// Asks every slave for `target` and waits up to `timeout_us` for all of them; a slave
    /// that does not get there is named with its state and AL status code.
    pub fn request_state(&mut self, target: AlState, timeout_us: i32) -> Result<(), BusError> {
        self.write_state(target);
        let ctx = self.ctx();
        // SAFETY: slave 0 stands for all slaves in SOEM's slave list.
        unsafe { sys::ecx_statecheck(ctx, 0, target as u16, timeout_us) };
        self.read_states();
        self.first_not_in(target)
    }

    /// Writes `target` to every slave's AL control register.
    fn write_state(&mut self, target: AlState) {
        self.s.slaves[0].state = target as u16;
        let ctx = self.ctx();
        // SAFETY: slave 0 stands for all slaves in SOEM's slave list.
        unsafe { sys::ecx_writestate(ctx, 0) };
    }

    fn first_not_in(&self, target: AlState) -> Result<(), BusError> {
        match self.slaves().into_iter().find(|s| s.state != target as u16) {
            Some(s) => Err(BusError::State {
                position: s.position,
                name: s.name,
                target: target.name(),
                state: al_state_text(s.state),
                code: s.al_code,
            }),
            None => Ok(()),
        }
    }

    /// Lets SOEM use CoE complete access on slave `position` or not (it uses it wherever the
    /// SII claims it); returns whether the SII offers it.
    pub fn allow_complete_access(&mut self, position: usize, allow: bool) -> bool {
        let offered = self.s.slaves[position].CoEdetails & COE_COMPLETE_ACCESS != 0;
        if !allow {
            self.s.slaves[position].CoEdetails &= !COE_COMPLETE_ACCESS;
        }
        offered
    }

    /// Sets the drives' layouts (by position; none for other slaves), which the process image
    /// is checked against and the cycle uses.
    pub fn set_layouts(&mut self, layouts: Vec<Option<Layout>>) {
        self.layouts = layouts;
    }

    /// Maps the process image (SOEM sizes each slave from the mapping it reads), checks every
    /// drive's against its layout, configures distributed clocks with SYNC0 at `cycle_ns` on
    /// the drives, and requests SAFE-OP.
    pub fn map_and_safe_op(&mut self, cycle_ns: u32) -> Result<(), BusError> {
        let n = self.slave_count();
        let ctx = self.ctx();
        // SAFETY: the IO map is IOMAP bytes; SOEM maps no more than it is given room for (checked below).
        let size = unsafe { sys::ecx_config_map_group(ctx, self.s.iomap.as_mut_ptr() as *mut c_void, 0) } as usize;
        if size > IOMAP {
            return Err(BusError::Config(format!(
                "the process image needs {size} bytes, more than the {IOMAP} reserved"
            )));
        }
        for s in self.slaves() {
            let Some(l) = self.layout(s.position).copied() else { continue };
            if s.output_bytes != l.rx.bytes || s.input_bytes != l.tx.bytes {
                return Err(BusError::Mapping {
                    position: s.position,
                    name: s.name,
                    outputs: s.output_bytes,
                    inputs: s.input_bytes,
                    want_outputs: l.rx.bytes,
                    want_inputs: l.tx.bytes,
                });
            }
        }
        // SAFETY: as above; DC configuration reads and writes the slaves' DC registers.
        unsafe {
            if sys::ecx_configdc(ctx) == 0 {
                return Err(BusError::NoDc);
            }
            for i in (1..=n).filter(|i| self.layout(*i).is_some()) {
                // SYNC0 half a cycle after the frame, so outputs are in place when it fires.
                sys::ecx_dcsync0(ctx, i as u16, 1, cycle_ns, (cycle_ns / 2) as i32);
            }
        }
        let g = &self.s.groups[0];
        self.expected_wkc = g.outputsWKC as i32 * 2 + g.inputsWKC as i32;
        self.request_state(AlState::SafeOp, 2_000_000)
    }

    /// Reads (index, sub) back and refuses it unless it holds `bytes`.
    pub fn check_back(&mut self, position: usize, index: u16, sub: u8, bytes: &[u8]) -> Result<(), BusError> {
        let read = self.sdo_read(position, index, sub)?;
        let mut w = [0u8; 4];
        w[..bytes.len()].copy_from_slice(bytes);
        let (wrote, mask) = (u32::from_le_bytes(w), u32::MAX >> (32 - 8 * bytes.len() as u32));
        if read & mask != wrote {
            return Err(BusError::Startup { position, index, sub, wrote, read: read & mask });
        }
        Ok(())
    }

    /// The process-data layout of the drive at `position` (none before configuration, or for
    /// a slave that is not a drive).
    pub fn layout(&self, position: usize) -> Option<&Layout> {
        self.layouts.get(position).and_then(|l| l.as_ref())
    }

    /// SAFE-OP to OP: process data flows while the slaves switch (they need valid outputs).
    pub fn go_operational(&mut self, timeout_us: i32) -> Result<(), BusError> {
        self.exchange(2000);
        self.write_state(AlState::Op);
        let ctx = self.ctx();
        let start = std::time::Instant::now();
        loop {
            self.exchange(2000);
            // SAFETY: as above; a short check per round so that the process data keeps flowing.
            let all = unsafe { sys::ecx_statecheck(ctx, 0, AlState::Op as u16, 1000) };
            if all == AlState::Op as u16 || start.elapsed().as_micros() as i32 > timeout_us {
                break;
            }
        }
        self.read_states();
        self.first_not_in(AlState::Op)
    }

    /// The working counter a complete exchange returns.
    pub fn expected_wkc(&self) -> i32 {
        self.expected_wkc
    }

    /// Sends the outputs and receives the inputs, waiting at most `timeout_us`; returns the
    /// working counter (negative when no frame came back).
    pub fn exchange(&mut self, timeout_us: i32) -> i32 {
        let ctx = self.ctx();
        let sent = std::time::Instant::now();
        // SAFETY: the process image was mapped by configure (before that SOEM sends nothing).
        unsafe { sys::ecx_send_processdata(ctx) };
        let deadline = sent + std::time::Duration::from_micros(timeout_us.max(0) as u64);
        self.wait_readable(sent, deadline);
        // SOEM must not look before the frame is there: a receive that times out gives its
        // datagram's index back, and the frame arriving after that is thrown away.
        let left = deadline.saturating_duration_since(std::time::Instant::now()).as_micros() as i32;
        // SAFETY: as above; the receive matches the frame just sent.
        unsafe { sys::ecx_receive_processdata(ctx, left.max(1)) }
    }

    /// Waits until a frame can be read or `deadline`: polling for the first [`SPIN`] (a frame
    /// is back in tens of µs, and waking a sleeping thread costs about as much again), then
    /// sleeping in ppoll, whose timeout is a high-resolution timer.
    fn wait_readable(&self, sent: std::time::Instant, deadline: std::time::Instant) {
        let mut fds = [libc::pollfd { fd: self.socket(), events: libc::POLLIN, revents: 0 }];
        let zero = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: ppoll on one valid pollfd; the timeout outlives the call.
        let poll = |fds: &mut [libc::pollfd; 1], t: &libc::timespec| unsafe {
            libc::ppoll(fds.as_mut_ptr(), 1, t, std::ptr::null())
        };
        while sent.elapsed() < SPIN {
            if poll(&mut fds, &zero) != 0 {
                return;
            }
            std::hint::spin_loop();
        }
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return;
            }
            let t =
                libc::timespec { tv_sec: left.as_secs() as libc::time_t, tv_nsec: left.subsec_nanos() as libc::c_long };
            // EINTR: wait again for what is left.
            if poll(&mut fds, &t) >= 0 || std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
                return;
            }
        }
    }

    /// Where slave `position`'s process data starts in the first byte of its outputs and
    /// inputs (SOEM packs slaves of fewer than 8 bits by bit), and its bits each way:
    /// (output start bit, output bits, input start bit, input bits).
    pub fn bit_layout(&self, position: usize) -> (u8, u16, u8, u16) {
        let sl = &self.s.slaves[position];
        (sl.Ostartbit, sl.Obits, sl.Istartbit, sl.Ibits)
    }

    /// The outputs of slave `position` (from 1).
    pub fn outputs(&mut self, position: usize) -> &mut [u8] {
        let sl = &self.s.slaves[position];
        if sl.outputs.is_null() {
            return &mut [];
        }
        // SAFETY: SOEM points outputs at Obytes bytes inside our IO map.
        unsafe { std::slice::from_raw_parts_mut(sl.outputs, sl.Obytes as usize) }
    }

    /// The outputs of slave `position` (from 1), to read.
    pub fn outputs_ref(&self, position: usize) -> &[u8] {
        let sl = &self.s.slaves[position];
        self.mapped(sl.outputs, sl.Obytes)
    }

    /// The inputs of slave `position` (from 1).
    pub fn inputs(&self, position: usize) -> &[u8] {
        let sl = &self.s.slaves[position];
        self.mapped(sl.inputs, sl.Ibytes)
    }

    /// The `len` bytes at `ptr`, where SOEM points a slave's outputs or inputs (nothing
    /// before the process image is mapped).
    fn mapped(&self, ptr: *const u8, len: u32) -> &[u8] {
        if ptr.is_null() {
            return &[];
        }
        // SAFETY: SOEM points a slave's outputs and inputs at Obytes and Ibytes bytes inside
        // our IO map, which lives as long as `self`.
        unsafe { std::slice::from_raw_parts(ptr, len as usize) }
    }

    /// Reads up to 4 bytes of an object over CoE.
    pub fn sdo_read(&mut self, position: usize, index: u16, sub: u8) -> Result<u32, BusError> {
        let mut v = 0u32;
        let mut size: c_int = 4;
        let ctx = self.ctx();
        // SAFETY: v is 4 writable bytes and size says so.
        let wkc = unsafe {
            sys::ecx_SDOread(
                ctx,
                position as u16,
                index,
                sub,
                0,
                &mut size,
                &mut v as *mut u32 as *mut c_void,
                SDO_TIMEOUT_US,
            )
        };
        if wkc <= 0 {
            return Err(BusError::Sdo { position, what: "upload", index, sub, abort: self.pop_abort() });
        }
        Ok(v)
    }

    /// Writes `bytes` (1, 2 or 4) to an object over CoE.
    pub fn sdo_write(&mut self, position: usize, index: u16, sub: u8, bytes: &[u8]) -> Result<(), BusError> {
        let ctx = self.ctx();
        // SAFETY: the context is live.
        if unsafe { sdo_write(ctx, position as u16, index, sub, bytes) } {
            Ok(())
        } else {
            Err(BusError::Sdo { position, what: "download", index, sub, abort: self.pop_abort() })
        }
    }

    /// Reads an ESC register of slave `position` (configured addressing).
    pub fn read_register(&mut self, position: usize, register: u16, buf: &mut [u8]) -> bool {
        let station = self.s.slaves[position].configadr;
        // SAFETY: the port is open; buf is writable for its length.
        unsafe {
            sys::ecx_FPRD(&mut self.s.port, station, register, buf.len() as u16, buf.as_mut_ptr() as *mut c_void, 2000)
                > 0
        }
    }

    /// The newest SDO abort code in SOEM's error list, if any (the list is emptied).
    fn pop_abort(&mut self) -> Option<u32> {
        let mut abort = None;
        for e in self.pop_errors() {
            if let SoemError::SdoAbort { code, .. } = e {
                abort = Some(code);
            }
        }
        abort
    }

    /// Empties SOEM's error list.
    pub fn pop_errors(&mut self) -> Vec<SoemError> {
        let mut out = Vec::new();
        let ctx = self.ctx();
        let mut e = MaybeUninit::<sys::ec_errort>::zeroed();
        // SAFETY: ecx_poperror fills e when it returns true.
        while unsafe { sys::ecx_poperror(ctx, e.as_mut_ptr()) } != 0 {
            // SAFETY: filled above.
            let e = unsafe { e.assume_init_ref() };
            let slave = e.Slave as usize;
            // SAFETY: the union member read matches the error type SOEM set.
            out.push(unsafe {
                match e.Etype {
                    sys::ec_err_type_EC_ERR_TYPE_SDO_ERROR => SoemError::SdoAbort {
                        slave,
                        index: e.Index,
                        sub: e.SubIdx,
                        code: e.__bindgen_anon_1.AbortCode as u32,
                    },
                    sys::ec_err_type_EC_ERR_TYPE_EMERGENCY => SoemError::Emergency {
                        slave,
                        code: e.__bindgen_anon_1.__bindgen_anon_1.ErrorCode,
                        register: e.__bindgen_anon_1.__bindgen_anon_1.ErrorReg,
                    },
                    sys::ec_err_type_EC_ERR_TYPE_MBX_ERROR => {
                        SoemError::Mailbox { slave, detail: e.__bindgen_anon_1.__bindgen_anon_1.ErrorCode }
                    }
                    sys::ec_err_type_EC_ERR_TYPE_PACKET_ERROR => SoemError::Packet {
                        slave,
                        index: e.Index,
                        sub: e.SubIdx,
                        code: e.__bindgen_anon_1.__bindgen_anon_1.ErrorCode,
                    },
                    other => SoemError::Other { slave, kind: other },
                }
            });
        }
        out
    }

    /// Asks every slave for INIT (best effort, for a clean stop).
    pub fn stop(&mut self) {
        let _ = self.request_state(AlState::Init, 500_000);
    }
}

impl Drop for Master {
    fn drop(&mut self) {
        // SAFETY: closes the sockets SOEM opened; the storage is freed after.
        unsafe { sys::ecx_close(&mut self.s.context) };
    }
}

/// One entry of SOEM's error list.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SoemError {
    /// An SDO transfer was aborted by the slave.
    SdoAbort {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// The code (abort code, or emergency error code).
        code: u32,
    },
    /// An emergency message from the slave.
    Emergency {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// The code (abort code, or emergency error code).
        code: u16,
        /// The error register (0x1001).
        register: u8,
    },
    /// A mailbox error.
    Mailbox {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// The mailbox error detail.
        detail: u16,
    },
    /// A malformed or unexpected mailbox packet.
    Packet {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// The code (abort code, or emergency error code).
        code: u16,
    },
    /// Another kind of error.
    Other {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// SOEM's error type.
        kind: u32,
    },
}

impl std::fmt::Display for SoemError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SoemError::SdoAbort { slave, index, sub, code } => {
                write!(f, "slave {slave}: SDO {index:#06x}:{sub:02x} aborted with {code:#010x}")
            }
            SoemError::Emergency { slave, code, register } => {
                write!(f, "slave {slave}: emergency {code:#06x} (error register {register:#04x})")
            }
            SoemError::Mailbox { slave, detail } => write!(f, "slave {slave}: mailbox error {detail:#06x}"),
            SoemError::Packet { slave, index, sub, code } => {
                write!(f, "slave {slave}: unexpected mailbox packet for {index:#06x}:{sub:02x} (code {code})")
            }
            SoemError::Other { slave, kind } => write!(f, "slave {slave}: error of type {kind}"),
        }
    }
}

fn if_index(name: &CStr) -> u32 {
    // SAFETY: name is NUL-terminated.
    unsafe { libc::if_nametoindex(name.as_ptr()) }
}

/// SDO download of 1, 2 or 4 bytes.
///
/// # Safety
/// `ctx` must be a live context.
unsafe fn sdo_write(ctx: *mut sys::ecx_contextt, slave: u16, index: u16, sub: u8, bytes: &[u8]) -> bool {
    let mut buf = [0u8; 4];
    buf[..bytes.len()].copy_from_slice(bytes);
    // SAFETY: buf holds bytes.len() readable bytes.
    unsafe {
        sys::ecx_SDOwrite(
            ctx,
            slave,
            index,
            sub,
            0,
            bytes.len() as c_int,
            buf.as_mut_ptr() as *mut c_void,
            SDO_TIMEOUT_US,
        ) > 0
    }
}

//! A raw AF_PACKET socket bound to one interface for EtherType 0x88A4, as an EtherCAT
//! slave's port sees the wire.

use std::ffi::CString;
use std::io;
use std::time::Duration;

const ETHERTYPE_ECAT: u16 = 0x88A4;

/// The socket.
pub struct RawSocket {
    fd: i32,
}

impl RawSocket {
    /// Opens `interface`; receives wait at most `timeout`.
    pub fn open(interface: &str, timeout: Duration) -> io::Result<Self> {
        let name = CString::new(interface)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "interface name contains NUL"))?;
        // SAFETY: plain system calls with valid arguments; the fd is owned by the result.
        unsafe {
            let index = libc::if_nametoindex(name.as_ptr());
            if index == 0 {
                return Err(io::Error::new(io::ErrorKind::NotFound, format!("no network interface {interface:?}")));
            }
            let fd = libc::socket(libc::AF_PACKET, libc::SOCK_RAW, ETHERTYPE_ECAT.to_be() as i32);
            if fd < 0 {
                let e = io::Error::last_os_error();
                return Err(io::Error::new(
                    e.kind(),
                    format!("raw socket: {e} (needs CAP_NET_RAW: run as root or grant it)"),
                ));
            }
            let sock = Self { fd };
            let mut addr: libc::sockaddr_ll = std::mem::zeroed();
            addr.sll_family = libc::AF_PACKET as u16;
            addr.sll_protocol = ETHERTYPE_ECAT.to_be();
            addr.sll_ifindex = index as i32;
            if libc::bind(
                fd,
                &addr as *const _ as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            ) != 0
            {
                return Err(io::Error::last_os_error());
            }
            let tv = libc::timeval { tv_sec: timeout.as_secs() as i64, tv_usec: timeout.subsec_micros() as i64 };
            if libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                &tv as *const _ as *const libc::c_void,
                std::mem::size_of::<libc::timeval>() as u32,
            ) != 0
            {
                return Err(io::Error::last_os_error());
            }
            // The kernel stamps each frame as it arrives (CLOCK_REALTIME: a clock step while a
            // frame waits misjudges that frame only): how long it then waited for us.
            let on: i32 = 1;
            if libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_TIMESTAMPNS,
                &on as *const _ as *const libc::c_void,
                std::mem::size_of::<i32>() as u32,
            ) != 0
            {
                return Err(io::Error::last_os_error());
            }
            Ok(sock)
        }
    }

    /// Receives one frame: its length and how long it waited in the socket. `None` when the
    /// timeout passed (or at once, with `wait` false, when no frame is there).
    pub fn recv(&self, buf: &mut [u8], wait: bool) -> io::Result<Option<(usize, Duration)>> {
        let flags = if wait { 0 } else { libc::MSG_DONTWAIT };
        let mut iov = libc::iovec { iov_base: buf.as_mut_ptr() as *mut libc::c_void, iov_len: buf.len() };
        // Room for one SCM_TIMESTAMPNS control message (a timespec), aligned for cmsghdr.
        let mut control = [0u64; 8];
        // SAFETY: msghdr is plain data; every pointer set below outlives the call.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control.as_mut_ptr() as *mut libc::c_void;
        msg.msg_controllen = std::mem::size_of_val(&control);
        // SAFETY: msg describes valid buffers of the lengths given.
        let n = unsafe { libc::recvmsg(self.fd, &mut msg, flags) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted => Ok(None),
                _ => Err(e),
            };
        }
        let mut queued = Duration::ZERO;
        // SAFETY: the kernel filled msg's control buffer; the CMSG macros walk it in bounds.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMPNS {
                    let stamp = std::ptr::read_unaligned(libc::CMSG_DATA(c) as *const libc::timespec);
                    let mut now: libc::timespec = std::mem::zeroed();
                    libc::clock_gettime(libc::CLOCK_REALTIME, &mut now);
                    let ns =
                        (now.tv_sec - stamp.tv_sec) as i128 * 1_000_000_000 + (now.tv_nsec - stamp.tv_nsec) as i128;
                    queued = Duration::from_nanos(ns.clamp(0, u64::MAX as i128) as u64);
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        Ok(Some((n as usize, queued)))
    }

    /// Sends one frame.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        // SAFETY: frame is valid for reads of its length.
        let n = unsafe { libc::send(self.fd, frame.as_ptr() as *const libc::c_void, frame.len(), 0) };
        if n < 0 { Err(io::Error::last_os_error()) } else { Ok(()) }
    }
}

impl Drop for RawSocket {
    fn drop(&mut self) {
        // SAFETY: the fd is ours and closed once.
        unsafe { libc::close(self.fd) };
    }
}

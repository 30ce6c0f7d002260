//! The mock bus on the local host: a network namespace holding one end of a veth pair with the
//! mock slaves behind it, and the other end in the host namespace for the master, as a real
//! NIC would be. Needs CAP_NET_ADMIN (namespaces, links) and CAP_NET_RAW (raw sockets).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use thiserror::Error;

/// What went wrong setting the bus up or down.
#[derive(Debug, Error)]
pub enum BusSetupError {
    /// A bus name that cannot make interface names.
    #[error("bus name {0:?}: use 1 to 9 characters from a-z, 0-9 and '-'")]
    Name(String),
    /// Not privileged.
    #[error(
        "{what} needs CAP_NET_ADMIN and CAP_NET_RAW: run as root (e.g. `sudo ravs bus up`) or grant them (`setcap cap_net_admin,cap_net_raw+ep`)"
    )]
    Privilege {
        /// What needed it.
        what: String,
    },
    /// A command failed.
    #[error("`{command}` failed: {stderr}")]
    Command {
        /// The command line.
        command: String,
        /// What it wrote to stderr.
        stderr: String,
    },
    /// The bus exists already.
    #[error("bus {0:?} is already up (`ravs bus down --name {0}` first)")]
    Exists(String),
    /// The mock did not come up.
    #[error("the mock slaves did not answer on {socket} within {seconds} s (log: {log})")]
    NoAnswer {
        /// The control socket.
        socket: PathBuf,
        /// Seconds waited.
        seconds: u64,
        /// The mock's log file.
        log: PathBuf,
    },
    /// File or process trouble.
    #[error("{what}: {source}")]
    Io {
        /// What needed it.
        what: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Names of one bus.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BusNames {
    /// The network namespace holding the slaves.
    pub netns: String,
    /// The master's interface (host namespace).
    pub master: String,
    /// The slaves' interface (inside the namespace).
    pub slave: String,
    /// Control socket of the mock.
    pub control: PathBuf,
    /// Pid file of the mock.
    pub pid: PathBuf,
    /// Log of the mock.
    pub log: PathBuf,
}

/// Where bus files live (`RAVS_RUN_DIR`, else a `ravs-bus` folder in the temp dir).
pub fn run_dir() -> PathBuf {
    std::env::var_os("RAVS_RUN_DIR").map(PathBuf::from).unwrap_or_else(|| std::env::temp_dir().join("ravs-bus"))
}

impl BusNames {
    /// Names for bus `name`: namespace `ravs-NAME`, interfaces `ravs-NAME0` (master) and
    /// `ravs-NAME1` (slaves).
    pub fn new(name: &str) -> Result<Self, BusSetupError> {
        if name.is_empty()
            || name.len() > 9
            || !name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
        {
            return Err(BusSetupError::Name(name.into()));
        }
        let dir = run_dir();
        Ok(Self {
            netns: format!("ravs-{name}"),
            master: format!("ravs-{name}0"),
            slave: format!("ravs-{name}1"),
            control: dir.join(format!("{name}.sock")),
            pid: dir.join(format!("{name}.pid")),
            log: dir.join(format!("{name}.log")),
        })
    }

    /// The bus name an interface `ravs-NAME0` belongs to.
    pub fn for_interface(interface: &str) -> Option<Self> {
        interface.strip_prefix("ravs-")?.strip_suffix('0').and_then(|n| Self::new(n).ok())
    }
}

fn ip(args: &[&str]) -> Result<(), BusSetupError> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|source| BusSetupError::Io { what: "running `ip` (package iproute2)".into(), source })?;
    if out.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    let command = format!("ip {}", args.join(" "));
    if stderr.contains("Operation not permitted") || stderr.contains("Permission denied") {
        return Err(BusSetupError::Privilege { what: command });
    }
    Err(BusSetupError::Command { command, stderr })
}

/// Whether the namespace of `names` exists.
pub fn is_up(names: &BusNames) -> bool {
    Path::new("/run/netns").join(&names.netns).exists()
}

/// Creates the namespace and veth pair and starts `mock_exe` inside with `mock_args` (plus
/// the interface and control socket); returns when the mock answers on its control socket.
pub fn up(names: &BusNames, mock_exe: &Path, mock_args: &[String]) -> Result<(), BusSetupError> {
    if is_up(names) {
        return Err(BusSetupError::Exists(names.netns.trim_start_matches("ravs-").into()));
    }
    if !mock_exe.is_file() {
        return Err(BusSetupError::Io {
            what: format!("the mock slave {} (build it: cargo build --release --workspace)", mock_exe.display()),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        });
    }
    let io = |what: &str| {
        let what = what.to_string();
        move |source| BusSetupError::Io { what, source }
    };
    std::fs::create_dir_all(run_dir()).map_err(io("creating the bus run directory"))?;
    ip(&["netns", "add", &names.netns])?;
    let rest = (|| {
        ip(&["link", "add", &names.master, "type", "veth", "peer", "name", &names.slave, "netns", &names.netns])?;
        // No IPv6 or other traffic of the host's own on the master's end.
        let _ = std::fs::write(format!("/proc/sys/net/ipv6/conf/{}/disable_ipv6", names.master), "1");
        ip(&["link", "set", &names.master, "up"])?;
        ip(&["-n", &names.netns, "link", "set", &names.slave, "up"])?;
        let log = std::fs::File::create(&names.log).map_err(io("creating the mock's log"))?;
        let child = Command::new("ip")
            .args(["netns", "exec", &names.netns])
            .arg(mock_exe)
            .arg("--interface")
            .arg(&names.slave)
            .arg("--control")
            .arg(&names.control)
            .args(mock_args)
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(io("the mock's log"))?)
            .stderr(log)
            .spawn()
            .map_err(io("starting the mock slave"))?;
        std::fs::write(&names.pid, child.id().to_string()).map_err(io("writing the pid file"))?;
        let start = Instant::now();
        let limit = Duration::from_secs(10);
        while crate::send_command(&names.control, "status").is_err() {
            if start.elapsed() > limit {
                return Err(BusSetupError::NoAnswer {
                    socket: names.control.clone(),
                    seconds: limit.as_secs(),
                    log: names.log.clone(),
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    })();
    if rest.is_err() {
        let _ = down(names);
    }
    rest
}

/// Stops the mock and removes the namespace (and with it the veth pair).
pub fn down(names: &BusNames) -> Result<(), BusSetupError> {
    if let Ok(pid) = std::fs::read_to_string(&names.pid) {
        if let Ok(pid) = pid.trim().parse::<i32>() {
            // SAFETY: a signal to a pid we started; at worst it no longer exists.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let start = Instant::now();
            // SAFETY: signal 0 only checks that the process exists.
            while unsafe { libc::kill(pid, 0) } == 0 && start.elapsed() < Duration::from_secs(5) {
                // Reap it if it is our child (it is when the same process brought the bus up).
                // SAFETY: waitpid with WNOHANG on a pid; harmless if not our child.
                unsafe { libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG) };
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let _ = std::fs::remove_file(&names.pid);
    }
    let _ = std::fs::remove_file(&names.control);
    if is_up(names) {
        ip(&["netns", "del", &names.netns])?;
    }
    // The host end goes with the namespace's end; remove it should it linger.
    if Path::new("/sys/class/net").join(&names.master).exists() {
        match ip(&["link", "del", &names.master]) {
            // Gone meanwhile: the kernel removes the pair asynchronously.
            Err(BusSetupError::Command { stderr, .. }) if stderr.contains("Cannot find device") => {}
            r => r?,
        }
    }
    Ok(())
}

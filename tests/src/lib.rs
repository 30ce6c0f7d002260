//! Helpers for the end-to-end tests in `tests/tests/`: the built `ravs` binary and the shared data.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `ravs` binary of the same build profile as the running test.
pub fn ravs_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/ravs
    let bin = exe.parent().and_then(|d| d.parent()).expect("target directory").join("ravs");
    assert!(bin.exists(), "{} not built: run the tests with `cargo test --workspace`", bin.display());
    bin
}

/// Runs `ravs` with `args`, capturing its output.
pub fn ravs(args: &[&str]) -> Output {
    Command::new(ravs_binary()).args(args).env("RAVS_LOG", "warn").output().expect("run ravs")
}

/// The shared data folder beside the checkout.
pub fn shared() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
}

/// A fresh empty scratch directory for one test: removed when it is dropped, unless the
/// thread is panicking (a failing test), when it is kept and its path printed, so that what
/// the test left there can be read.
pub fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("ravs-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    Scratch(d)
}

/// A test's scratch directory (see [`scratch`]); derefs to its path.
#[derive(Debug)]
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test files kept in {}", self.0.display());
        } else if let Err(e) = std::fs::remove_dir_all(&self.0) {
            eprintln!("warning: removing {}: {e}", self.0.display());
        }
    }
}

/// A test's mock bus is down: its log goes with it when the test passed, and is kept, its path
/// printed, when it failed. The run folder goes too once it is empty (other buses' files keep it).
pub fn bus_log_done(log: &std::path::Path) {
    if std::thread::panicking() {
        eprintln!("the mock bus's log is kept in {}", log.display());
        return;
    }
    let _ = std::fs::remove_file(log);
    if let Some(dir) = log.parent() {
        let _ = std::fs::remove_dir(dir);
    }
}

/// A mock EtherCAT bus for one test (`ravs bus up`), taken down when dropped.
pub struct MockBus {
    /// Its name: the test's tag and the process id.
    pub name: String,
    /// The master's end of the veth pair.
    pub interface: String,
    /// The mock's control socket (fault injection, status).
    pub control: PathBuf,
    /// The mock's log.
    pub log: PathBuf,
}

impl MockBus {
    /// A bus named after `tag`, with `ravs bus up`'s further arguments `extra`.
    pub fn up(tag: &str, extra: &[&str]) -> Self {
        let name = format!("{tag}{}", std::process::id() % 10000);
        let _ = ravs(&["bus", "down", "--name", &name]);
        let mut args = vec!["bus", "up", "--name", &name];
        args.extend_from_slice(extra);
        let o = ravs(&args);
        assert!(o.status.success(), "bus up: {:?}", text(&o));
        let names = mock_slave::bus::BusNames::new(&name).unwrap();
        Self { interface: names.master, control: names.control, log: names.log, name }
    }

    /// Sends the mock a command (`status`, `unplug 3`, ...) and returns its answer.
    pub fn inject(&self, command: &str) -> String {
        mock_slave::send_command(&self.control, command).unwrap_or_else(|e| panic!("{command}: {e}"))
    }
}

impl Drop for MockBus {
    fn drop(&mut self) {
        let o = ravs(&["bus", "down", "--name", &self.name]);
        assert!(o.status.success() || std::thread::panicking(), "bus down: {:?}", text(&o));
        bus_log_done(&self.log);
    }
}

/// Standard output and error as text.
pub fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// A global allocator that counts allocations, for tests proving a hot path allocates nothing:
/// declare `#[global_allocator] static A: ravs_tests::Counting = ravs_tests::Counting;`.
pub struct Counting;

static ALLOCATIONS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

thread_local! {
    // Const-initialised and without a destructor: usable from inside the allocator.
    static THREAD_ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count() {
    ALLOCATIONS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// Allocations (and reallocations) so far in this process, when [`Counting`] is the allocator.
/// Counts every thread, the test harness's too: for work spread over worker threads.
pub fn allocations() -> usize {
    ALLOCATIONS.load(std::sync::atomic::Ordering::SeqCst)
}

/// Allocations (and reallocations) so far on the calling thread: for work on one thread, not
/// disturbed by what the test harness's own threads allocate meanwhile.
pub fn thread_allocations() -> usize {
    THREAD_ALLOCATIONS.with(|c| c.get())
}

// SAFETY: every call is passed on unchanged to the system allocator, which upholds
// GlobalAlloc's contract; counting touches only atomics and a const thread-local.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's layout, as GlobalAlloc::alloc requires.
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        // SAFETY: `p` came from this allocator, i.e. from System, with layout `l`.
        unsafe { std::alloc::System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: as for dealloc, and `n` is the caller's new size.
        unsafe { std::alloc::System.realloc(p, l, n) }
    }
}

/// Renders `inside(x, y)` (continuous coordinates, pixel centres at +0.5) with 8x8 supersampling:
/// `fg` inside, `bg` outside.
pub fn render(w: usize, h: usize, fg: f64, bg: f64, inside: impl Fn(f64, f64) -> bool) -> Vec<u8> {
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut hits = 0;
            for sy in 0..8 {
                for sx in 0..8 {
                    let (px, py) = (x as f64 + (sx as f64 + 0.5) / 8.0, y as f64 + (sy as f64 + 0.5) / 8.0);
                    hits += inside(px, py) as u32;
                }
            }
            let a = hits as f64 / 64.0;
            img[y * w + x] = (bg + (fg - bg) * a).round() as u8;
        }
    }
    img
}

/// A scene with rectangles, a disc, a chequer patch and noise.
pub fn scene(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng(seed);
    let base = render(w, h, 200.0, 60.0, |x, y| {
        let (fx, fy) = (x / w as f64, y / h as f64);
        let rect = (0.1..0.45).contains(&fx) && (0.15..0.6).contains(&fy);
        let disc = (fx - 0.7).powi(2) + (fy - 0.35).powi(2) < 0.03;
        let cheq = (0.55..0.9).contains(&fx)
            && (0.65..0.9).contains(&fy)
            && ((x / 9.0).floor() as i64 + (y / 9.0).floor() as i64) % 2 == 0;
        rect ^ disc ^ cheq
    });
    base.into_iter().map(|v| (v as i64 + rng.below(7) as i64 - 3).clamp(0, 255) as u8).collect()
}

/// A seeded xorshift generator: deterministic test data without a dependency.
pub struct Rng(pub u64);

impl Rng {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// A value in 0..n.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }

    /// A value in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Checks that the process binary `exe` refuses a cell file with a bad value, naming the
/// file, the key and the range, with a non-zero exit.
pub fn refuses_a_bad_config(exe: &str) {
    let dir = scratch(&format!(
        "bad-config-{}",
        std::path::Path::new(exe).file_name().and_then(|n| n.to_str()).unwrap_or("bin")
    ));
    let file = dir.join("bad.toml");
    let demo = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../rt-config/profiles/demo.toml"))
        .expect("demo profile");
    std::fs::write(&file, demo.replace("width = 640", "width = 9000")).expect("write bad config");
    let o = Command::new(exe).arg("--config").arg(&file).output().expect("run the process");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml: `camera.width` = 9000: expected 16..=4096 pixels"), "{err}");
}

/// A running process, killed when dropped.
pub struct Proc {
    /// The process.
    pub child: Child,
    /// Its log (stderr).
    pub log: PathBuf,
}

impl Proc {
    /// Starts the ravs binary `name` (beside `ravs`) on the cell file `config`, logging at
    /// info into `log`.
    pub fn start(name: &str, config: &Path, log: PathBuf) -> Self {
        let exe = ravs_binary().with_file_name(name);
        let err = std::fs::File::create(&log).unwrap();
        let child = Command::new(&exe)
            .arg("--config")
            .arg(config)
            .env("RAVS_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("{}: {e}", exe.display()));
        Self { child, log }
    }

    /// Whether it still runs.
    pub fn running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// Fails the test with its exit status and log if it has exited (a wait on its output
    /// then ends at once, not at its timeout).
    pub fn assert_running(&mut self) {
        if let Some(status) = self.child.try_wait().unwrap() {
            let log = std::fs::read_to_string(&self.log).unwrap_or_default();
            panic!("{} exited ({status}); its log:\n{log}", self.log.display());
        }
    }

    /// Sends it `signal`.
    pub fn signal(&mut self, signal: rustix::process::Signal) {
        let pid = rustix::process::Pid::from_raw(self.child.id() as i32).unwrap();
        rustix::process::kill_process(pid, signal).unwrap();
    }

    /// SIGTERM, and the exit status within 5 s.
    pub fn terminate(mut self) -> std::process::ExitStatus {
        self.signal(rustix::process::Signal::TERM);
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(Instant::now() < deadline, "no exit within 5 s of SIGTERM");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGKILL, and waited for.
    pub fn kill(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if std::thread::panicking() {
            // A failed test shows what its processes said: on CI that is all there is to go on.
            let log = std::fs::read_to_string(&self.log).unwrap_or_default();
            let tail: Vec<&str> = log.lines().rev().take(40).collect();
            eprintln!("--- last lines of {} ---", self.log.display());
            for line in tail.iter().rev() {
                eprintln!("{line}");
            }
        }
    }
}

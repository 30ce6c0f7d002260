//! The EtherCAT master against the mock slaves over a real veth pair in a network namespace:
//! SOEM itself configures the drives, and every fault is injected into the mock's frames.
//! Needs CAP_NET_ADMIN and CAP_NET_RAW (CI runs as root). The tests share the two cores with
//! nothing else, so they run one at a time.

use ethercat::drives::{AXES, Drives, Fault, bring_up};
use ethercat::plan::ChainPlan;
use ethercat::{BusError, axes};
use ravs_tests::{MockBus, ravs, text};
use std::sync::Mutex;

static SERIAL: Mutex<()> = Mutex::new(());

#[global_allocator]
static ALLOCATOR: ravs_tests::Counting = ravs_tests::Counting;
const CYCLE_NS: u32 = 1_000_000;
const PRODUCT: u32 = 0x0040_2001;
/// The sample ESI file of the mock's devices.
const ESI: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../runtime/esi/tests/data/ravs-mock.xml");
/// Another vendor's drive, from its ESI file only: the mock takes its identity and defaults.
const ACME_ESI: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../runtime/esi/tests/data/acme-servo.xml");

fn demo_axes() -> [ethercat::axes::Axis; AXES] {
    axes::from_cell(&rt_config::demo()).unwrap()
}

/// The demo cell's chain: six ravs drives in CSP.
fn demo_plan() -> ChainPlan {
    ChainPlan::from_cell(&rt_config::demo()).unwrap()
}

/// A bus for the test `tag` with its drives in OP and enabled, `tolerance` bad cycles allowed.
fn enabled_drives(tag: &str, tolerance: u32) -> (MockBus, Drives) {
    enabled_chain(tag, &[], demo_plan(), tolerance)
}

/// The mock of `mock_args` brought up by `plan`, its drives enabled.
fn enabled_chain(tag: &str, mock_args: &[&str], plan: ChainPlan, tolerance: u32) -> (MockBus, Drives) {
    let bus = MockBus::up(tag, mock_args);
    let master = bring_up(&bus.interface, &plan, CYCLE_NS, |_| {}).unwrap();
    let mut d = Drives::new(master, plan, demo_axes(), CYCLE_NS, tolerance).unwrap();
    d.set_enabled(true);
    until_ready(&mut d, 50);
    (bus, d)
}

/// Cycles with `qd` until the drives are ready (at most `limit` cycles).
fn until_ready(d: &mut Drives, limit: usize) -> usize {
    for i in 0..limit {
        if d.cycle(&[0.0; AXES]).ready {
            return i;
        }
    }
    panic!("drives not ready after {limit} cycles: {:?}, fault {:?}", d.states(), d.fault());
}

/// Setpoints move within the velocity and acceleration limits, cycle to cycle, for every
/// drive that follows them (a drive that is not enabled ignores them, and its setpoint tracks
/// its encoder so that it is enabled where it stands).
struct NoJump {
    last: [f64; AXES],
    v: [f64; AXES],
    following: [bool; AXES],
}

impl NoJump {
    fn new(d: &Drives) -> Self {
        Self {
            last: d.setpoints(),
            v: [0.0; AXES],
            following: d.states().map(|s| s == cia402::State::OperationEnabled),
        }
    }

    /// One cycle with `qd`, checked.
    fn cycle(
        &mut self,
        d: &mut Drives,
        qd: &[f64; AXES],
        ax: &[ethercat::axes::Axis; AXES],
    ) -> ethercat::drives::Outcome {
        let out = d.cycle(qd);
        self.check(d, ax);
        out
    }

    fn check(&mut self, d: &Drives, ax: &[ethercat::axes::Axis; AXES]) {
        let dt = CYCLE_NS as f64 * 1e-9;
        let s = d.setpoints();
        for i in 0..AXES {
            let following = d.states()[i] == cia402::State::OperationEnabled;
            let v = (s[i] - self.last[i]) / dt;
            if !(following && self.following[i]) {
                self.following[i] = following;
                self.v[i] = if following { 0.0 } else { v };
                continue;
            }
            assert!(v.abs() <= ax[i].limits.velocity * (1.0 + 1e-9), "joint {}: {v} rad/s over the limit", i + 1);
            assert!(
                (v - self.v[i]).abs() <= ax[i].limits.acceleration * dt * (1.0 + 1e-6) + 1e-9,
                "joint {}: setpoint jumped ({} -> {v} rad/s)",
                i + 1,
                self.v[i]
            );
            self.v[i] = v;
        }
        self.last = s;
    }
}

/// `cycles` of a smooth velocity profile on every joint of enabled drives: no fault, no jump,
/// every joint moves, and every encoder trails its setpoint within the lag (so it is read
/// from where its drive's mapping puts it). Returns the allocations the cycles made.
fn follows_a_sine(d: &mut Drives, cycles: usize) -> usize {
    let ax = demo_axes();
    let start = d.setpoints();
    let mut guard = NoJump::new(d);
    let mut worst = [0.0f64; AXES];
    let mut moved = [0.0f64; AXES];
    let before = ravs_tests::thread_allocations();
    for k in 0..cycles {
        let t = k as f64 * 1e-3;
        let qd: [f64; AXES] = std::array::from_fn(|i| 0.3 * ax[i].limits.velocity * (std::f64::consts::PI * t).sin());
        let out = d.cycle(&qd);
        assert!(out.fault.is_none(), "{:?}", out.fault);
        guard.check(d, &ax);
        if out.wkc_ok {
            for i in 0..AXES {
                worst[i] = worst[i].max((out.q[i] - d.setpoints()[i]).abs());
                moved[i] = moved[i].max((out.q[i] - start[i]).abs());
            }
        }
    }
    let allocated = ravs_tests::thread_allocations() - before;
    for i in 0..AXES {
        // The sine's largest excursion, half of it allowing for the acceleration ramp.
        let t = (cycles as f64 * 1e-3).min(1.0);
        let peak = 0.3 * ax[i].limits.velocity * (1.0 - (std::f64::consts::PI * t).cos()) / std::f64::consts::PI;
        assert!(moved[i] > 0.5 * peak, "joint {} barely moved: {moved:?}", i + 1);
        // The mock lags by 2 ms: the encoder trails the setpoint by about v·τ, far inside the
        // 200000-count following window.
        let window = 200_000.0 / ax[i].counts_per_rad.abs();
        assert!(worst[i] < 0.5 * window, "joint {}: following error {} rad (window {window})", i + 1, worst[i]);
        assert!(worst[i] > 0.0, "joint {}: encoder never differed from the setpoint: is it read?", i + 1);
    }
    allocated
}

#[test]
fn soem_configures_six_mock_drives_and_they_follow_a_csp_trajectory() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bus = MockBus::up("op", &[]);
    let mut steps = Vec::new();
    let mut master = bring_up(&bus.interface, &demo_plan(), CYCLE_NS, |s| steps.push(s.to_string())).unwrap();
    assert_eq!(steps.len(), 4, "{steps:?}");
    let slaves = master.slaves();
    assert_eq!(slaves.len(), 6);
    for s in &slaves {
        assert_eq!(
            (s.name.as_str(), s.dc, s.output_bytes, s.input_bytes, s.state),
            (mock_slave::profile::Profile::Ravs.device_name(), true, 11, 17, 8),
            "{s:?}"
        );
    }
    // PDO assignment went over CoE, and DC SYNC0 runs at the cycle time on every drive.
    assert_eq!(master.sdo_read(3, 0x1C12, 1).unwrap(), 0x1600);
    assert_eq!(master.sdo_read(3, 0x1018, 2).unwrap(), PRODUCT);
    assert!(matches!(master.sdo_read(3, 0x2345, 0), Err(BusError::Sdo { abort: Some(0x0602_0000), .. })));
    for p in 1..=6 {
        let (mut act, mut cycle) = ([0u8; 1], [0u8; 4]);
        assert!(master.read_register(p, 0x0981, &mut act) && master.read_register(p, 0x09A0, &mut cycle));
        assert_eq!((act[0], u32::from_le_bytes(cycle)), (3, CYCLE_NS), "slave {p}");
    }
    let ax = demo_axes();
    let mut d = Drives::new(master, demo_plan(), ax, CYCLE_NS, 20).unwrap();
    // A new Drives enables nothing on its own.
    for _ in 0..20 {
        assert!(!d.cycle(&[0.0; AXES]).ready);
    }
    assert!(d.states().iter().all(|s| *s != cia402::State::OperationEnabled), "{:?}", d.states());
    d.set_enabled(true);
    let start = d.setpoints();
    let enabling = until_ready(&mut d, 50);
    assert!(enabling <= 6, "CiA 402 enabling took {enabling} cycles");
    assert_eq!(d.setpoints(), start, "enabling moved the setpoints");
    // Two seconds of a smooth velocity profile on every joint.
    assert_eq!(follows_a_sine(&mut d, 2000), 0, "the cycle allocated");
    assert!(d.all_lost_cycles() < 20, "{} cycles lost on an idle bus", d.all_lost_cycles());
}

#[test]
fn in_csv_the_drives_follow_the_velocity() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut cell = rt_config::demo();
    cell.bus.mode = rt_config::BusMode::Csv;
    let (_bus, mut d) = enabled_chain("csv", &[], ChainPlan::from_cell(&cell).unwrap(), 20);
    let ax = demo_axes();
    let start = d.cycle(&[0.0; AXES]).q;
    let qd: [f64; AXES] = std::array::from_fn(|i| 0.2 * ax[i].limits.velocity);
    let mut guard = NoJump::new(&d);
    let mut out = guard.cycle(&mut d, &qd, &ax);
    for _ in 0..1000 {
        out = guard.cycle(&mut d, &qd, &ax);
        assert!(out.fault.is_none(), "{:?}", out.fault);
    }
    assert_eq!(d.master().sdo_read(1, 0x6061, 0).unwrap() as u8 as i8, cia402::mode::CSV);
    for i in 0..AXES {
        // 1 s at 0.2 v_max after the acceleration ramp: the encoder moved about that far, and
        // tracks the integrated setpoint within the velocity lag.
        let moved = out.q[i] - start[i];
        assert!(
            (moved - d.setpoints()[i] + start[i]).abs() < 0.01 * ax[i].limits.velocity,
            "joint {}: moved {moved}, setpoint {}",
            i + 1,
            d.setpoints()[i] - start[i]
        );
        assert!(moved > 0.15 * ax[i].limits.velocity, "joint {}: moved {moved}", i + 1);
    }
}

#[test]
fn a_wrong_identity_or_slave_count_is_refused_naming_the_slave() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    {
        let bus = MockBus::up("id", &["--wrong-identity", "4"]);
        match bring_up(&bus.interface, &demo_plan(), CYCLE_NS, |_| {}) {
            Err(e @ BusError::Identity { position: 4, field: "product code", found: 0x0040_2002, .. }) => {
                let want = "slave 4 (ravs mock CiA402 drive, planned as joint 4 drive): product code";
                assert!(e.to_string().starts_with(want), "{e}")
            }
            other => panic!("{:?}", other.err()),
        }
        // The CLI says the same and fails.
        let o = ravs(&["bus", "scan", "--op", "--interface", &bus.interface]);
        let (out, err) = text(&o);
        assert!(!o.status.success() && err.contains("slave 4") && err.contains("product code"), "{out}\n{err}");
    }
    let bus = MockBus::up("count", &["--slaves", "5"]);
    match bring_up(&bus.interface, &demo_plan(), CYCLE_NS, |_| {}) {
        Err(e @ BusError::SlaveCount { found: 5, expected: 6 }) => assert!(e.to_string().contains("found 5 slaves")),
        other => panic!("{:?}", other.err()),
    }
}

/// A cell of the demo with `extra` appended (its `bus.slaves` and `bus.models`).
fn cell_with(extra: &str, mode: rt_config::BusMode) -> rt_config::CellConfig {
    let mut c = rt_config::parse(&format!("{}\n{extra}", rt_config::DEMO), "test cell").unwrap();
    c.bus.mode = mode;
    c
}

/// A `bus.models.NAME` entry for mock profile `p`, with `more` lines.
fn model(name: &str, p: mock_slave::profile::Profile, more: &str) -> String {
    let id = p.identity();
    format!(
        "[bus.models.{name}]\nvendor = {}\nproduct = {}\nrevision = {}\n{more}\n",
        id.vendor, id.product, id.revision
    )
}

/// The layout a mapping of `objects` (RxPDO 0x1600, TxPDO 0x1A00) gives in CSP.
fn layout_of(rx: &[u16], tx: &[u16]) -> cia402::mapping::Layout {
    use cia402::mapping::{Entry, Mapping, Pdo};
    let pdo = |index, list: &[u16]| Pdo { index, entries: list.iter().map(|o| Entry::known(*o).unwrap()).collect() };
    cia402::mapping::Layout::new(&Mapping { rx: vec![pdo(0x1600, rx)], tx: vec![pdo(0x1A00, tx)] }, cia402::mode::CSP)
        .unwrap()
}

#[test]
fn every_drive_profile_reaches_op_enables_and_follows_csp() {
    use cia402::objects::*;
    use mock_slave::profile::Profile;
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let standard = cia402::mapping::Layout::new(&cia402::mapping::Mapping::standard(), cia402::mode::CSP).unwrap();
    let without_error_code = layout_of(
        &[CONTROLWORD, MODES_OF_OPERATION, TARGET_POSITION, TARGET_VELOCITY],
        &[STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL],
    );
    let cases = [
        // Another family's defaults in another order: rewritten to what the cell asks, here
        // without the error code, which then comes over SDO on a fault.
        (Profile::DriveB, "tx = [\"0x6041\", \"0x6064\", \"0x606C\"]", without_error_code),
        // A fixed mapping: kept as the drive reports it, the mode set over SDO.
        (Profile::Fixed, "", layout_of(&[CONTROLWORD, TARGET_POSITION], &[STATUSWORD, POSITION_ACTUAL, ERROR_CODE])),
        // No 0x60F4 and no 0x603F: left out, the rest mapped as asked.
        (
            Profile::Minimal,
            "",
            layout_of(
                &[CONTROLWORD, MODES_OF_OPERATION, TARGET_POSITION, TARGET_VELOCITY],
                &[STATUSWORD, MODES_DISPLAY, POSITION_ACTUAL, VELOCITY_ACTUAL],
            ),
        ),
    ];
    assert_ne!(cases[2].2, standard);
    for (profile, more, want) in cases {
        let mut extra = model("m", profile, more);
        for j in 1..=6 {
            extra += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"m\"\n");
        }
        let plan = ChainPlan::from_cell(&cell_with(&extra, rt_config::BusMode::Csp)).unwrap();
        let six = [profile.name(); 6].join(",");
        let (bus, mut d) = enabled_chain("prof", &["--slaves", &six], plan, 20);
        for p in 1..=6 {
            assert_eq!(d.master().layout(p), Some(&want), "{} slave {p}", profile.name());
            let mode = d.master().sdo_read(p, MODES_DISPLAY, 0).unwrap();
            assert_eq!(mode as u8 as i8, cia402::mode::CSP, "{} slave {p}: mode", profile.name());
        }
        assert_eq!(follows_a_sine(&mut d, 1000), 0, "{}: the cycle allocated", profile.name());
        if profile == Profile::DriveB {
            // The error code is not in its inputs: the fault report reads it over SDO.
            bus.inject("fault 3 0x7305");
            let fault = (0..50).find_map(|_| d.cycle(&[0.0; AXES]).fault).expect("the drive fault is seen");
            assert_eq!(fault, Fault::Drive { slave: 3, code: 0x7305, cycles: 20 }, "{fault}");
        }
    }
}

#[test]
fn a_mixed_chain_of_a_coupler_io_and_two_drive_kinds_runs() {
    use mock_slave::profile::Profile;
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let chain = "coupler,dio8,drive-b,drive,drive-b,drive,drive-b,drive";
    let mut extra =
        String::from("[[bus.slaves]]\nrole = \"coupler\"\n[[bus.slaves]]\nrole = \"io\"\nproduct = 0x808\n");
    // Joints in another order than the positions.
    for (j, m) in [(2, "b"), (1, ""), (3, "b"), (4, ""), (6, "b"), (5, "")] {
        extra += &format!("[[bus.slaves]]\njoint = {j}\n");
        if !m.is_empty() {
            extra += &format!("model = \"{m}\"\n");
        }
    }
    // The second kind's identity and mapping from its ESI file: its own 11-byte defaults.
    extra += &format!("[bus.models.b]\nesi = \"{ESI}\"\nesi_device = \"RAVS-DRIVE-B\"\n");
    let plan = ChainPlan::from_cell(&cell_with(&extra, rt_config::BusMode::Csp)).unwrap();
    assert_eq!(plan.drive_positions().unwrap(), [4, 3, 5, 6, 8, 7]);
    assert_eq!(plan.slaves[2].identity.product, Some(Profile::DriveB.identity().product));
    let (bus, mut d) = enabled_chain("mixed", &["--slaves", chain], plan, 20);
    let sizes: Vec<_> = d.master().slaves().iter().map(|s| (s.output_bytes, s.input_bytes)).collect();
    assert_eq!(sizes, [(0, 0), (1, 1), (11, 11), (11, 17), (11, 11), (11, 17), (11, 11), (11, 17)]);
    assert_eq!(follows_a_sine(&mut d, 1000), 0, "the cycle allocated");
    // The I/O terminal's process data passes both ways while the drives run.
    bus.inject("input 2 0xa5");
    d.master().outputs(2)[0] = 0x3C;
    let seen = (0..100).any(|_| {
        d.cycle(&[0.0; AXES]);
        d.master().inputs(2) == [0xA5]
    });
    assert!(seen, "the terminal's inputs never arrived: {:?}", d.master().inputs(2));
    assert!(
        bus.inject("status").contains("2: dio8 al 8 code 0x0000 outputs 0x3c inputs 0xa5"),
        "{}",
        bus.inject("status")
    );
}

#[test]
fn a_mapping_that_cannot_run_the_drive_is_refused_naming_slave_object_and_abort() {
    use mock_slave::profile::Profile;
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let refused = |profile: Profile, more: &str, mode| {
        let mut extra = model("m", profile, more);
        for j in 1..=6 {
            extra += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"m\"\n");
        }
        let plan = ChainPlan::from_cell(&cell_with(&extra, mode)).unwrap();
        let bus = MockBus::up("deny", &["--slaves", &[profile.name(); 6].join(",")]);
        let e = bring_up(&bus.interface, &plan, CYCLE_NS, |_| {}).map(|_| ()).unwrap_err();
        // Nothing half-configured went on to OP.
        let mut m = ethercat::Master::open(&bus.interface).unwrap();
        m.read_states();
        assert!(m.slaves().iter().all(|s| s.state & 0x0F != 8), "{:?}", m.slaves());
        e
    };
    // A fixed mapping without the target velocity cannot run CSV.
    let e = refused(Profile::Fixed, "", rt_config::BusMode::Csv);
    assert!(matches!(&e, BusError::Layout { position: 1, refused: Some((0x1C12, 0, 0x0601_0002)), .. }), "{e:?}");
    let text = e.to_string();
    for want in [
        "slave 1 (ravs mock CiA402 drive, fixed PDOs)",
        "0x60ff (target velocity) is not in its RxPDO",
        "0x06010002 (attempt to write a read-only object)",
    ] {
        assert!(text.contains(want), "{want:?} missing: {text}");
    }
    // A mapping larger than the SyncManager takes: refused by the drive, and said.
    let big = "tx = [\"0x6041\", \"0x6064\", \"0x606C\", \"0x60F4\", \"0x603F\", \"0x0000:00/32\", \"0x0000:00/32\", \"0x0000:00/32\"]";
    let e = refused(Profile::DriveB, big, rt_config::BusMode::Csp).to_string();
    assert!(e.contains("0x6041 (statusword) is not in its TxPDO") && e.contains("0x06040042"), "{e}");
}

#[test]
fn the_cli_lists_pdos_and_reads_and_writes_sdos() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bus = MockBus::up("sdo", &["--slaves", "drive-b,drive-minimal,coupler"]);
    let i = bus.interface.as_str();
    let o = ravs(&["bus", "pdos", "--json", "--interface", i]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v[0]["tx"][0]["entries"][1]["index"], "0x6064", "drive-b maps the position second: {out}");
    assert_eq!(v[0]["tx"][0]["entries"][1]["bit_offset"], 16);
    assert_eq!((v[0]["output_bits"].as_u64(), v[1]["input_bits"].as_u64()), (Some(88), Some(88)));
    assert_eq!(v[2]["coe"], false);
    let o = ravs(&["bus", "pdos", "--slave", "2", "--interface", i]);
    assert!(text(&o).0.contains("bit   24  0x6064:00/32 position actual value"), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "write", "1", "0x6065:00", "u32", "123456", "--interface", i]);
    assert!(o.status.success() && text(&o).0.contains("reads back 123456"), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "read", "1", "0x6065:00", "--interface", i]);
    assert!(text(&o).0.contains("= 123456"), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "write", "1", "0x60C2:02", "i8", "-3", "--interface", i]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "read", "1", "0x60C2:02", "--type", "i8", "--interface", i]);
    assert!(text(&o).0.contains("= -3 (0xfd, i8)"), "{:?}", text(&o));
    // Refusals name the slave, the object and the abort code in words.
    let o = ravs(&["bus", "sdo", "read", "2", "0x60F4:00", "--interface", i]);
    let err = text(&o).1;
    assert!(
        !o.status.success()
            && err.contains("slave 2: SDO upload 0x60f4:00 failed: abort code 0x06020000 (the object does not exist"),
        "{err}"
    );
    let o = ravs(&["bus", "sdo", "write", "1", "0x6041:00", "u16", "1", "--interface", i]);
    assert!(text(&o).1.contains("0x06010002 (attempt to write a read-only object)"), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "write", "1", "0x6060:00", "i8", "300", "--interface", i]);
    assert!(text(&o).1.contains("expected a number that fits i8"), "{:?}", text(&o));
    let o = ravs(&["bus", "sdo", "read", "4", "0x6041:00", "--interface", i]);
    assert!(text(&o).1.contains("slave 4: the bus holds 3 slaves"), "{:?}", text(&o));
    let o = ravs(&["bus", "sii", "1", "--interface", i]);
    let out = text(&o).0;
    assert!(out.contains("CoE: SDO, PDO assign, PDO configuration") && out.contains("serial number 1"), "{out}");
    assert!(text(&ravs(&["bus", "sii", "3", "--interface", i])).0.contains("mailbox: none"));
    // An ESI file's devices, and a malformed one refused with the line.
    let o = ravs(&["bus", "esi", "--json", ESI]);
    let v: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert_eq!((v[1]["type"].as_str(), v[1]["rx"][0]["fixed"].as_bool()), (Some("RAVS-DRIVE-FIXED"), Some(true)));
    assert_eq!(v[0]["dc"][0]["assign_activate"], "0x0300");
    let bad = ravs_tests::scratch("esi");
    let file = bad.join("bad.xml");
    std::fs::write(&file, std::fs::read_to_string(ESI).unwrap().replace("<BitLen>8</BitLen>", "<BitLen>-8</BitLen>"))
        .unwrap();
    let o = ravs(&["bus", "esi", file.to_str().unwrap()]);
    assert!(
        !o.status.success() && text(&o).1.contains("bad.xml:29: <BitLen>: \"-8\": expected a number"),
        "{:?}",
        text(&o)
    );
}

/// Runs `phase` until one attempt passes, at most [`ATTEMPTS`]: the software slave shares
/// two cores with everything else, and a host stall of a few ms (no frame answered, then
/// several at once) is as many bad cycles in a row as the tolerance, a fault that the
/// implementation under test did not cause. A phase that fails every time fails the test
/// with each attempt's reason; between attempts the drives are reset and enabled again.
fn with_attempts<T>(d: &mut Drives, what: &str, mut phase: impl FnMut(&mut Drives) -> Result<T, String>) -> T {
    let mut failed = Vec::new();
    loop {
        match phase(d) {
            Ok(v) => {
                if !failed.is_empty() {
                    eprintln!("{what}: passed on attempt {} after {failed:?}", failed.len() + 1);
                }
                return v;
            }
            Err(e) => failed.push(e),
        }
        assert!(failed.len() < ATTEMPTS, "{what}: failed {ATTEMPTS} attempts: {failed:?}");
        d.request_reset();
        until_ready(d, 2000);
    }
}

/// Attempts of a phase that a host stall can spoil (see [`with_attempts`]).
const ATTEMPTS: usize = 3;

/// A counter of the mock's status line.
fn mock_count(bus: &MockBus, key: &str) -> u64 {
    let status = bus.inject("status");
    status
        .split_whitespace()
        .skip_while(|w| *w != key)
        .nth(1)
        .and_then(|n| n.trim_end_matches(';').parse().ok())
        .unwrap_or_else(|| panic!("no {key} in {status}"))
}

#[test]
fn one_percent_frame_loss_is_counted_without_a_fault_reaction_and_late_frames_are_lost() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (bus, mut d) = enabled_drives("loss", 3);
    assert!(bus.inject("drop 0.01").starts_with("ok"));
    with_attempts(&mut d, "1% loss", |d| {
        let (dropped_before, lost_before) = (mock_count(&bus, "dropped"), d.all_lost_cycles());
        for _ in 0..3000 {
            let out = d.cycle(&[0.05; AXES]);
            if let Some(f) = out.fault {
                return Err(format!("a fault on 1% loss: {f}"));
            }
        }
        let dropped = mock_count(&bus, "dropped") - dropped_before;
        let lost = d.all_lost_cycles() - lost_before;
        assert!((10..=70).contains(&dropped), "{dropped} of 3000 dropped at 1%");
        // Every dropped frame is a lost cycle; a few more are the host's.
        assert!(lost >= dropped && lost <= dropped + 10, "lost {lost} for {dropped} dropped");
        Ok(())
    });
    // Late answers: 100 µs late is still in time; 1.5 ms late is past the 750 µs timeout and
    // lost (a blocking recv would wait out a jiffy, 4 ms at HZ=250, and take it). 100 µs falls
    // in the master's spin: an answer after the spin wakes it from ppoll, and on a VM that
    // wake-up alone can take longer than the timeout (a 300 µs sleep took 600 µs median and
    // over 1 ms one time in ten), so three in a row are a fault now and then.
    assert!(bus.inject("drop 0").starts_with("ok") && bus.inject("delay 1 100").starts_with("ok"));
    let in_time = with_attempts(&mut d, "100 µs late", |d| {
        let mut in_time = 0;
        for _ in 0..100 {
            let out = d.cycle(&[0.0; AXES]);
            if let Some(f) = out.fault {
                return Err(format!("a fault on answers 100 µs late: {f}"));
            }
            if out.wkc_ok {
                assert!(out.roundtrip_ns >= 100_000, "{out:?}");
                in_time += 1;
            }
        }
        Ok(in_time)
    });
    // A frame may still be lost on the way when the host stalls.
    assert!(in_time >= 95, "{in_time} of 100 delayed frames in time");
    assert!(bus.inject("delay 1 1500").starts_with("ok"));
    // On a quiet host the third late frame is the fault. A master starved past 1.5 ms between
    // sending and its timeout finds the late answer there and takes it in time, which breaks
    // the run of three; so the fault gets 200 cycles to come, not 20 (seen on a busy 2-core host).
    let fault = (0..200).find_map(|_| d.cycle(&[0.0; AXES]).fault).expect("late frames made no fault");
    assert!(matches!(fault, Fault::Bus { cycles: 3, .. }), "{fault}");
}

#[test]
fn an_unplugged_slave_stops_the_arm_without_a_jump_and_a_reset_recovers() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tolerance = 3;
    let (bus, mut d) = enabled_drives("plug", tolerance);
    let ax = demo_axes();
    let mut guard = NoJump::new(&d);
    let qd: [f64; AXES] = std::array::from_fn(|i| 0.5 * ax[i].limits.velocity);
    for _ in 0..500 {
        assert!(d.cycle(&qd).ready);
        guard.check(&d, &ax);
    }
    assert!(bus.inject("unplug 4").contains("plugged 3/6"));
    let mut faulted_after = None;
    for k in 0..3000 {
        let out = d.cycle(&qd);
        guard.check(&d, &ax);
        if let (None, Some(f)) = (faulted_after, &out.fault) {
            faulted_after = Some(k);
            assert!(matches!(f, Fault::Bus { slave: 4, .. }), "{f}");
            assert!(f.to_string().contains("slave 4"), "{f}");
        }
        assert!(!out.ready || faulted_after.is_none());
    }
    let k = faulted_after.expect("no fault after unplugging");
    assert!(k < tolerance as usize + 2, "fault after {k} cycles, tolerance {tolerance}");
    assert!(guard.v.iter().all(|v| *v == 0.0), "still moving: {:?}", guard.v);
    // The state read's reply lost for 6 ms (SOEM's own three tries; it then reads state 0 on
    // every slave, as a stalled host does): the read is made again, so the report does not
    // name slave 1.
    assert!(bus.inject("lose 3 after 1").starts_with("ok"));
    d.master().read_states();
    let states: Vec<u16> = d.master().slaves().iter().map(|s| s.state).collect();
    assert_eq!(states, [8, 8, 8, 0, 0, 0], "AL states after a lost reply");
    // Back in, reset: configured again, enabled from where the arm stands.
    assert!(bus.inject("plug 4").contains("plugged 6/6"));
    // The first 40 frames of the reconfiguration lost (a starved host loses them in bursts):
    // more than one attempt's worth, so the bus comes back on a later one.
    assert!(bus.inject("lose 40 after 0").starts_with("ok"));
    d.request_reset();
    until_ready(&mut d, 200);
    assert!(d.recovery_attempts > 1, "the loss did not fail the first attempt");
    assert!(d.fault().is_none());
    // Enabled where each drive stands: the first setpoints are the encoders' positions (the
    // unplugged drives stopped where the cable was pulled, short of the braking setpoints).
    let out = d.cycle(&[0.0; AXES]);
    for (i, axis) in ax.iter().enumerate() {
        assert!(
            (d.setpoints()[i] - out.q[i]).abs() < 2.0 / axis.counts_per_rad.abs(),
            "joint {}: setpoint {} but the drive is at {}",
            i + 1,
            d.setpoints()[i],
            out.q[i]
        );
    }
    // Running again: 200 cycles ready. A host stall right after the reconfiguration (the
    // freshly configured mock starved for as many cycles as the tolerance: seen once on a
    // busy 2-core machine, slaves 4 to 6 not counted for 3 cycles) is a fault the master did
    // not cause; the phase is then reset and run again, at most three times.
    with_attempts(&mut d, "running after the recovery", |d| {
        let mut guard = NoJump::new(d);
        for k in 0..200 {
            let out = d.cycle(&qd);
            if let Some(f) = out.fault {
                return Err(format!("cycle {k}: {f}"));
            }
            assert!(out.ready, "cycle {k}: not ready without a fault: {:?}", d.states());
            guard.check(d, &ax);
        }
        Ok(())
    });
}

#[test]
fn frames_that_queued_behind_a_stalled_mock_are_left_unanswered() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A tolerance the stall fits in: this test is about what comes back after it.
    let (bus, mut d) = enabled_drives("stall", 200);
    let stale = || -> u64 {
        let status = bus.inject("status");
        status
            .split_whitespace()
            .skip_while(|w| *w != "stale")
            .nth(1)
            .unwrap_or_else(|| panic!("{status}"))
            .trim_end_matches(';')
            .parse()
            .unwrap()
    };
    let (stale_before, lost_before) = (stale(), d.all_lost_cycles());
    // The mock stops reading for 50 ms, as when the host takes its CPU away: the master's
    // frames queue in its socket, and each cycle waits out its 750 µs.
    assert!(bus.inject("stall 50").starts_with("ok"));
    let mut good_in_a_row = 0;
    for _ in 0..5000 {
        let out = d.cycle(&[0.0; AXES]);
        assert!(out.fault.is_none(), "{:?}", out.fault);
        good_in_a_row = if out.wkc_ok { good_in_a_row + 1 } else { 0 };
        if good_in_a_row == 50 && d.all_lost_cycles() > lost_before {
            break;
        }
    }
    assert_eq!(good_in_a_row, 50, "the bus did not come back after the stall");
    // Every frame older than 2 ms when the mock came back went unanswered: only the last few
    // of the stall (and none of those after it) were answered, too late for their cycles.
    let (stale, lost) = (stale() - stale_before, d.all_lost_cycles() - lost_before);
    assert!(lost >= 20, "only {lost} cycles lost in a 50 ms stall");
    assert!(stale <= lost && stale + 5 >= lost, "{stale} frames left unanswered of {lost} lost");
}

#[test]
fn a_drive_fault_and_a_safeop_fallback_are_reported_and_reset() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (bus, mut d) = enabled_drives("fault", 3);
    let ax = demo_axes();
    let qd: [f64; AXES] = std::array::from_fn(|i| -0.2 * ax[i].limits.velocity);
    let mut guard = NoJump::new(&d);
    for _ in 0..200 {
        d.cycle(&qd);
        guard.check(&d, &ax);
    }
    bus.inject("fault 2 0x7305");
    let fault = (0..10).find_map(|_| guard.cycle(&mut d, &qd, &ax).fault).expect("drive fault not seen");
    assert_eq!(fault, Fault::Drive { slave: 2, code: 0x7305, cycles: 3 });
    assert!(fault.to_string().contains("0x7305"), "{fault}");
    for _ in 0..1000 {
        d.cycle(&qd);
        guard.check(&d, &ax);
    }
    d.request_reset();
    until_ready(&mut d, 50);
    assert_eq!(d.states(), [cia402::State::OperationEnabled; AXES]);
    let mut guard = NoJump::new(&d);

    // A slave that falls back to SAFE-OP stops writing outputs: the working counter tells.
    for _ in 0..100 {
        d.cycle(&qd);
        guard.check(&d, &ax);
    }
    bus.inject("safeop 5 0x001b");
    let fault = (0..10).find_map(|_| guard.cycle(&mut d, &qd, &ax).fault).expect("SAFE-OP fallback not seen");
    match &fault {
        Fault::Bus { slave: 5, al_code: 0x001B, state, .. } => {
            assert!(ethercat::master::al_state_text(*state).contains("SAFE-OP"), "{fault}")
        }
        other => panic!("{other}"),
    }
    assert!(fault.to_string().contains("sync manager watchdog"), "{fault}");
    for _ in 0..1000 {
        d.cycle(&qd);
        guard.check(&d, &ax);
    }
    d.request_reset();
    until_ready(&mut d, 200);
}

#[test]
fn the_cli_scans_runs_op_and_injects_faults() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bus = MockBus::up("cli", &[]);
    let o = ravs(&["bus", "scan", "--op", "--seconds", "1", "--interface", &bus.interface]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    for want in ["6 slaves on", "0x00402001", "scan: 6 slaves", "SAFE-OP", "  OP", "drives enabled", "INIT"] {
        assert!(out.contains(want), "{want:?} missing:\n{out}");
    }
    let o = ravs(&["bus", "fault", "--name", &bus.name, "unplug 9"]);
    assert!(!o.status.success() && text(&o).1.contains("slave must be 1..=6"), "{:?}", text(&o));
    // Without CAP_NET_ADMIN the bus cannot be made, and the error says what to do.
    let o = std::process::Command::new("setpriv")
        .args(["--inh-caps=-all", "--bounding-set=-net_admin,-net_raw", "--"])
        .arg(ravs_tests::ravs_binary())
        .args(["bus", "up", "--name", "nopriv"])
        .output()
        .expect("setpriv (util-linux)");
    let err = text(&o).1;
    assert!(!o.status.success() && err.contains("CAP_NET_ADMIN"), "{err}");
    let _ = ravs(&["bus", "down", "--name", "nopriv"]);
    ravs_tests::bus_log_done(&mock_slave::bus::BusNames::new("nopriv").unwrap().log);
}

#[test]
fn the_cycle_needs_the_chains_enable_input_stops_when_it_opens_and_releases_the_brake_only_while_enabled() {
    use cell::cycle::{Cycle, Handled};
    use cell::drive::EthercatDrive;
    use cell::law::ServoCommand;
    use shm_schemas::{CommandKind, Mode, OperatorCommand, Refusal, faults};
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bus = MockBus::up("gate", &["--slaves", "dio8,drive,drive,drive,drive,drive,drive"]);
    let mut extra = String::from("[[bus.slaves]]\nrole = \"io\"\ninputs = { enable = 1 }\noutputs = { brake = 2 }\n");
    for j in 1..=6 {
        extra += &format!("[[bus.slaves]]\njoint = {j}\n");
    }
    let mut cell = cell_with(&extra, rt_config::BusMode::Csp);
    cell.bus.interface = bus.interface.clone();
    cell.bus.fault_cycles = 250;
    cell.control.enable_input = Some("enable".into());
    cell.control.brake_release_output = Some("brake".into());
    let drive = EthercatDrive::open(&cell).unwrap();
    let q = drive.positions();
    let mut c = Cycle::new(&cell, Box::new(drive), q, false).unwrap();
    let mut sequence = 0;
    let mut send = |c: &mut Cycle, mut command: OperatorCommand| {
        sequence += 1;
        command.sequence = sequence;
        match c.command(&command, ipc::clock::now_ns(), &ServoCommand::NONE) {
            Handled::Done(r) => r,
            Handled::ToLaw => unreachable!(),
        }
    };
    let run = |c: &mut Cycle, limit: usize, until: &dyn Fn(&Cycle) -> bool| {
        (0..limit).find(|_| {
            c.step(ipc::clock::now_ns(), &ServoCommand::NONE);
            until(c)
        })
    };
    let brake = || bus.inject("status").lines().find(|l| l.contains("dio8")).map(str::to_string).unwrap_or_default();
    // The terminal's inputs are all off: the drives may not be enabled.
    run(&mut c, 50, &|c| c.state().faults & faults::ENABLE_INPUT_OFF != 0).expect("the input's state is seen");
    let r = send(&mut c, OperatorCommand::new(CommandKind::Enable, 0));
    assert_eq!(r.refusal(), Some(Refusal::EnableInputOff), "{}", r.reason());
    // Closed: enabled, holding, the brake released.
    bus.inject("input 1 0x01");
    run(&mut c, 200, &|c| c.state().faults & faults::ENABLE_INPUT_OFF == 0).expect("the input closes");
    assert!(send(&mut c, OperatorCommand::new(CommandKind::Enable, 0)).accepted());
    run(&mut c, 500, &|c| c.mode() == Mode::Hold).expect("the drives enable");
    run(&mut c, 5, &|_| false);
    assert!(brake().contains("outputs 0x02"), "{}", brake());
    // A jog on joint 1, and the input opens mid-motion: a quick stop, then disabled.
    let mut jog = OperatorCommand::new(CommandKind::Jog, 0);
    jog.values[0] = 0.3;
    assert!(send(&mut c, jog).accepted());
    run(&mut c, 80, &|c| c.qd()[0] > 0.05).expect("the jog moves");
    bus.inject("input 1 0x00");
    run(&mut c, 200, &|c| c.mode() == Mode::QuickStop).expect("a quick stop");
    let a = kinematics::RobotChain::chain(&cell.robot).unwrap().limits()[0].acceleration;
    let last = std::cell::Cell::new(c.qd()[0]);
    run(&mut c, 2000, &|c| {
        assert!(last.get() - c.qd()[0] <= a * 1e-3 + 1e-12, "braked harder than the limit");
        last.set(c.qd()[0]);
        c.mode() == Mode::Disabled
    })
    .expect("disabled after the stop");
    assert_eq!(c.qd()[0], 0.0);
    run(&mut c, 5, &|_| false);
    assert!(brake().contains("outputs 0x00"), "the brake is applied when disabled: {}", brake());
    // Closed again: the drives stay disabled until an operator enables them.
    bus.inject("input 1 0x01");
    run(&mut c, 200, &|c| c.state().faults & faults::ENABLE_INPUT_OFF == 0).expect("the input closes");
    let moved_on = run(&mut c, 300, &|c| c.mode() != Mode::Disabled);
    assert_eq!(moved_on, None, "left Disabled by itself: {:?} {:?}", c.mode(), c.state());
    assert!(send(&mut c, OperatorCommand::new(CommandKind::Enable, 0)).accepted());
    run(&mut c, 500, &|c| c.mode() == Mode::Hold).expect("enabled again");
}

#[test]
fn a_drive_the_mock_takes_from_an_esi_file_comes_up_with_that_files_identity_and_defaults() {
    use cia402::mapping::{Entry, Layout, Mapping, Pdo};
    use cia402::objects::*;
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut extra = format!("[bus.models.acme]\nesi = \"{ACME_ESI}\"\nesi_device = \"ACME-SERVO-7\"\n");
    for j in 1..=6 {
        extra += &format!("[[bus.slaves]]\njoint = {j}\nmodel = \"acme\"\n");
    }
    let plan = ChainPlan::from_cell(&cell_with(&extra, rt_config::BusMode::Csp)).unwrap();
    let six = ["ACME-SERVO-7"; 6].join(",");
    let (bus, mut d) = enabled_chain("acme", &["--esi", ACME_ESI, "--slaves", &six], plan, 20);
    let pdo = |index, list: &[u16]| Pdo { index, entries: list.iter().map(|o| Entry::known(*o).unwrap()).collect() };
    let want = Layout::new(
        &Mapping {
            rx: vec![pdo(0x1600, &[CONTROLWORD, TARGET_POSITION]), pdo(0x1601, &[TARGET_VELOCITY, MODES_OF_OPERATION])],
            tx: vec![pdo(
                0x1A00,
                &[STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL, FOLLOWING_ERROR, ERROR_CODE, MODES_DISPLAY],
            )],
        },
        cia402::mode::CSP,
    )
    .unwrap();
    for p in 1..=6 {
        let s = d.master().slave(p);
        assert_eq!((s.vendor, s.product, s.revision), (0x00AC_E000, 0x107, 0x0001_0002), "slave {p}");
        assert_eq!(s.name, "ACME Servo 7 (CiA402)");
        assert_eq!(d.master().layout(p), Some(&want), "slave {p}");
    }
    assert_eq!(follows_a_sine(&mut d, 1000), 0, "the cycle allocated");
    // The error code comes in the process data: a fault names it without a mailbox read.
    bus.inject("fault 2 0x2310");
    let fault = (0..50).find_map(|_| d.cycle(&[0.0; AXES]).fault).expect("the drive fault is seen");
    assert!(matches!(fault, Fault::Drive { slave: 2, code: 0x2310, .. }), "{fault}");
}

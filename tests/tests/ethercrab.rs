//! The mock slaves against a master that was not written here: ethercrab, an EtherCAT master
//! implemented independently of SOEM, over the same veth pair. What it reads from the mock
//! (identity, names, SyncManager roles, DC features, the PDO mapping over CoE) and how it
//! brings a chain up (SYNC0 set up only where the ESC reports enhanced DC sync, OP requested
//! before the first outputs) differ from SOEM's, so a mock that only SOEM could drive fails
//! here. Needs CAP_NET_RAW and CAP_NET_ADMIN (CI runs as root).

use ethercrab::subdevice_group::DcConfiguration;
use ethercrab::{DcSync, MainDevice, MainDeviceConfig, PduStorage, Timeouts, std::ethercat_now};
use ravs_tests::MockBus;
use std::collections::HashMap;
use std::time::Duration;

/// Another vendor's drive, from its ESI file only.
const ACME_ESI: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../runtime/esi/tests/data/acme-servo.xml");
const MAX_SUBDEVICES: usize = 8;
const MAX_PDI: usize = 256;
static PDU_STORAGE: PduStorage<16, { PduStorage::element_size(1100) }> = PduStorage::new();

/// Where the master finds a drive's objects in its process data: byte offsets in the outputs
/// (RxPDOs) and inputs (TxPDOs), keyed by object index, as the drive reports its mapping.
#[derive(Default)]
struct Offsets {
    outputs: HashMap<u16, usize>,
    inputs: HashMap<u16, usize>,
    output_bytes: usize,
    input_bytes: usize,
}

/// Reads `sm`'s (0x1C12 or 0x1C13) assigned PDOs and their entries over CoE.
async fn mapping<S>(d: &ethercrab::SubDeviceRef<'_, S>, sm: u16) -> (HashMap<u16, usize>, usize)
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let mut offsets = HashMap::new();
    let mut bits = 0usize;
    let count = d.sdo_read::<u8>(sm, 0).await.unwrap();
    for i in 1..=count {
        let pdo = d.sdo_read::<u16>(sm, i).await.unwrap();
        for j in 1..=d.sdo_read::<u8>(pdo, 0).await.unwrap() {
            let entry = d.sdo_read::<u32>(pdo, j).await.unwrap();
            offsets.insert((entry >> 16) as u16, bits / 8);
            bits += (entry & 0xFF) as usize;
        }
    }
    (offsets, bits.div_ceil(8))
}

/// CiA 402's next controlword toward Operation enabled from `statusword`.
fn toward_enabled(statusword: u16) -> u16 {
    match statusword & 0x6F {
        0x40 | 0x60 => 0x06, // switch on disabled: shut down
        0x21 => 0x07,        // ready to switch on: switch on
        0x23 | 0x27 => 0x0F, // switched on: enable operation
        _ if statusword & 0x08 != 0 => 0x80,
        _ => 0x06,
    }
}

#[test]
fn ethercrab_brings_the_mixed_mock_chain_to_op_and_its_drives_follow_csp() {
    let slaves = "coupler,dio8,drive,drive-b,drive-fixed,drive-minimal,ACME-SERVO-7";
    let bus = MockBus::up("crab", &["--esi", ACME_ESI, "--slaves", slaves]);
    let (tx, rx, pdu_loop) = PDU_STORAGE.try_split().unwrap();
    // Generous timeouts: on a busy 2-core machine the software slaves may answer late, and
    // what is checked here is what they answer, not how fast. The mailbox's too: at
    // ethercrab's default second, a starved slave's SDO answer once came too late in CI.
    let timeouts = Timeouts {
        pdu: Duration::from_secs(1),
        state_transition: Duration::from_secs(10),
        mailbox_echo: Duration::from_secs(10),
        mailbox_response: Duration::from_secs(10),
        ..Timeouts::default()
    };
    let config = MainDeviceConfig { dc_static_sync_iterations: 200, ..MainDeviceConfig::default() };
    let main = MainDevice::new(pdu_loop, timeouts, config);
    let task = ethercrab::std::tx_rx_task(&bus.interface, tx, rx).expect("a raw socket on the master's veth");
    std::thread::spawn(move || smol::block_on(task));

    smol::block_on(async {
        let mut group = main.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(ethercat_now).await.expect("scan");
        let mut drives: Vec<Option<Offsets>> = Vec::new();
        for (i, mut d) in group.iter_mut(&main).enumerate() {
            // The order code (SII string named by OrderIdx) is what ethercrab calls the name.
            assert_eq!(d.name(), slaves.split(',').nth(i).unwrap(), "slave {}", i + 1);
            let id = d.identity();
            assert_eq!(id.serial, i as u32 + 1);
            let vendor = if i == 6 { 0x00AC_E000 } else { 0x0A55 };
            assert_eq!(id.vendor_id, vendor, "slave {}", i + 1);
            assert_eq!(d.dc_support(), ethercrab::DcSupport::Bits64, "slave {}", i + 1);
            if i < 2 {
                drives.push(None);
                continue;
            }
            let (outputs, output_bytes) = mapping(&d, 0x1C12).await;
            let (inputs, input_bytes) = mapping(&d, 0x1C13).await;
            for object in [0x6040, 0x607A] {
                assert!(outputs.contains_key(&object), "slave {} maps no {object:#06x}", i + 1);
            }
            for object in [0x6041, 0x6064] {
                assert!(inputs.contains_key(&object), "slave {} maps no {object:#06x}", i + 1);
            }
            if !outputs.contains_key(&0x6060) {
                d.sdo_write(0x6060, 0, 8i8).await.expect("mode CSP");
            }
            d.set_dc_sync(DcSync::Sync0);
            drives.push(Some(Offsets { outputs, inputs, output_bytes, input_bytes }));
        }

        let group = group.into_pre_op_pdi(&main).await.expect("PRE-OP with the process image");
        // ethercrab sized each slave's process data from what it read itself: the same bytes as
        // the mapping the drive reports over CoE.
        for (i, d) in group.iter(&main).enumerate() {
            let io = d.io_raw();
            let want = drives[i]
                .as_ref()
                .map_or((usize::from(i == 1), usize::from(i == 1)), |o| (o.input_bytes, o.output_bytes));
            assert_eq!((io.inputs().len(), io.outputs().len()), want, "slave {} (inputs, outputs)", i + 1);
        }
        let dc = DcConfiguration {
            start_delay: Duration::from_millis(20),
            sync0_period: Duration::from_millis(1),
            sync0_shift: Duration::ZERO,
        };
        let group = group.configure_dc_sync(&main, dc).await.expect("SYNC0");
        let group = group.into_safe_op(&main).await.expect("SAFE-OP: the drives accept ethercrab's SYNC0");
        // ethercrab requests OP first and sends outputs after: the drives wait for them.
        let group = group.request_into_op(&main).await.expect("OP requested");
        let mut exchanges = 0;
        while !group.tx_rx_dc(&main).await.expect("process data").all_op() {
            exchanges += 1;
            assert!(exchanges < 5000, "not all slaves in OP after {exchanges} exchanges");
            smol::Timer::after(Duration::from_millis(1)).await;
        }

        // Enable each drive, then ramp its target 20 counts a cycle for 300 cycles and hold.
        // The mock steps its drives once per SYNC0 period a frame brings, so how far they got
        // depends on frames, not on how the machine scheduled them.
        let (ramp, hold, step) = (300, 100, 20i32);
        let mut start: Vec<Option<i32>> = vec![None; drives.len()];
        let mut target = vec![0i32; drives.len()];
        let mut moving = vec![0u32; drives.len()];
        let mut cycles = 0;
        while moving.iter().zip(&drives).any(|(&m, d)| d.is_some() && m < ramp + hold) {
            cycles += 1;
            assert!(cycles < 20_000, "drives not through their ramp after {cycles} cycles: {moving:?}");
            group.tx_rx_dc(&main).await.expect("process data");
            for (i, d) in group.iter(&main).enumerate() {
                let mut io = d.io_raw_mut();
                let Some(o) = &drives[i] else {
                    if i == 1 {
                        io.outputs()[0] = 0xA5;
                    }
                    continue;
                };
                let inputs = io.inputs();
                let word = |at: usize| u16::from_le_bytes([inputs[at], inputs[at + 1]]);
                let long = |at: usize| i32::from_le_bytes(inputs[at..at + 4].try_into().unwrap());
                let (statusword, position) = (word(o.inputs[&0x6041]), long(o.inputs[&0x6064]));
                if statusword & 0x6F == 0x27 {
                    start[i].get_or_insert(position);
                    if moving[i] < ramp {
                        target[i] += step;
                    }
                    moving[i] += 1;
                } else {
                    assert!(start[i].is_none(), "slave {} left Operation enabled: {statusword:#06x}", i + 1);
                    target[i] = position;
                }
                let controlword = toward_enabled(statusword);
                let out = io.outputs();
                out[o.outputs[&0x6040]..][..2].copy_from_slice(&controlword.to_le_bytes());
                out[o.outputs[&0x607A]..][..4].copy_from_slice(&target[i].to_le_bytes());
                if let Some(&at) = o.outputs.get(&0x6060) {
                    out[at] = 8;
                }
            }
            smol::Timer::after(Duration::from_millis(1)).await;
        }
        group.tx_rx_dc(&main).await.expect("process data");
        for (i, d) in group.iter(&main).enumerate() {
            let Some(o) = &drives[i] else { continue };
            let io = d.io_raw();
            let position = i32::from_le_bytes(io.inputs()[o.inputs[&0x6064]..][..4].try_into().unwrap());
            let moved = position - start[i].unwrap();
            let want = step * ramp as i32;
            assert!((moved - want).abs() <= 5, "slave {}: moved {moved} counts of {want}", i + 1);
        }
    });
    // The digital outputs ethercrab wrote reached the I/O terminal.
    let status = bus.inject("status");
    assert!(status.contains("dio8 al 8 code 0x0000 outputs 0xa5"), "{status}");
}

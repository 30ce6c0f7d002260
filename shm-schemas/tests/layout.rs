//! Layouts are pinned (a change must bump SCHEMA_VERSION), headers are checked against their
//! payload, and the types really travel through iceoryx2 shared memory.

use core::mem::{align_of, offset_of, size_of};
use iceoryx2::prelude::*;
use shm_schemas::*;

#[test]
fn layouts_are_pinned() {
    assert_eq!((size_of::<FrameHeader>(), align_of::<FrameHeader>()), (72, 8));
    assert_eq!(
        [
            offset_of!(FrameHeader, schema),
            offset_of!(FrameHeader, format),
            offset_of!(FrameHeader, sequence),
            offset_of!(FrameHeader, capture_ns),
            offset_of!(FrameHeader, exposure_us),
            offset_of!(FrameHeader, width),
            offset_of!(FrameHeader, height),
            offset_of!(FrameHeader, stride)
        ],
        [0, 4, 8, 16, 24, 28, 32, 36]
    );
    assert_eq!((size_of::<CornerSample>(), size_of::<EdgePointSample>(), size_of::<StageTimestamps>()), (12, 8, 40));
    assert_eq!(offset_of!(FeatureSet, frame_sequence), 8);
    assert_eq!(offset_of!(FeatureSet, times), 16);
    assert_eq!(offset_of!(FeatureSet, threshold_low), 56);
    assert_eq!(offset_of!(FeatureSet, frames_dropped), 80);
    assert_eq!(offset_of!(FeatureSet, frames_processed), 88);
    assert_eq!(offset_of!(FeatureSet, camera_frames_lost), 96);
    assert_eq!(offset_of!(FeatureSet, corners), 104);
    assert_eq!(offset_of!(FeatureSet, edge_points), 104 + 12 * MAX_CORNERS);
    assert_eq!(size_of::<FeatureSet>(), 104 + 12 * MAX_CORNERS + 8 * MAX_EDGE_POINTS);
    assert_eq!(offset_of!(RobotState, joint_positions), 24);
    assert_eq!(offset_of!(RobotState, servo_error_px), 24 + 96);
    assert_eq!(offset_of!(RobotState, cycle_overruns), 152);
    assert_eq!(offset_of!(RobotState, bus_startup_lost_cycles), 184);
    assert_eq!(offset_of!(RobotState, drive_states), 192);
    assert_eq!(offset_of!(RobotState, drive_error_codes), 204);
    assert_eq!(offset_of!(RobotState, last_command), 216);
    assert_eq!((size_of::<CommandResult>(), align_of::<CommandResult>()), (24 + REASON_BYTES, 8));
    assert_eq!(
        (size_of::<RobotState>(), align_of::<RobotState>()),
        (216 + 24 + REASON_BYTES + 8 + 2 * 14 * 8 + 8 * MAX_DESIRED + 8 + 48, 8)
    );
    assert_eq!(offset_of!(OperatorCommand, desired), 24);
    assert_eq!(offset_of!(OperatorCommand, pose), 24 + 8 * MAX_DESIRED);
    assert_eq!(offset_of!(OperatorCommand, values), 24 + 8 * MAX_DESIRED + 48);
    assert_eq!(size_of::<OperatorCommand>(), 24 + 8 * MAX_DESIRED + 96);
    assert_eq!(offset_of!(CommandRecord, command), 8);
    assert_eq!(offset_of!(CommandRecord, result), 8 + size_of::<OperatorCommand>());
    assert_eq!(
        (size_of::<CommandRecord>(), align_of::<CommandRecord>()),
        (8 + size_of::<OperatorCommand>() + size_of::<CommandResult>(), 8)
    );
}

fn header(format: u32, w: u32, h: u32, stride: u32) -> FrameHeader {
    FrameHeader {
        schema: SCHEMA_VERSION,
        format,
        sequence: 7,
        capture_ns: 1,
        exposure_us: 500,
        width: w,
        height: h,
        stride,
        ..FrameHeader::default()
    }
}

#[test]
fn frame_headers_are_checked_against_their_payload() {
    assert_eq!(header(1, 640, 480, 640).validate(640 * 480), Ok(PixelFormat::Grey8));
    assert_eq!(header(3, 640, 480, 2048).validate(2048 * 479 + 1920), Ok(PixelFormat::Rgb8));
    assert_eq!(
        header(3, 640, 480, 1000).validate(1 << 20).unwrap_err().to_string(),
        "frame 7: stride 1000 is smaller than a row of 1920 bytes"
    );
    assert_eq!(
        header(1, 640, 480, 640).validate(1000).unwrap_err().to_string(),
        "frame 7: payload of 1000 bytes is shorter than the 307200 that 640x480 at stride 640 need"
    );
    assert_eq!(
        header(2, 640, 480, 640).validate(1 << 20).unwrap_err(),
        SchemaError::BadValue { field: "frame format", value: 2 }
    );
    assert!(header(1, 0, 480, 640).validate(1 << 20).is_err());
    assert!(matches!(FrameHeader::default().validate(1 << 20), Err(SchemaError::Version { theirs: 0, .. })));
    let old = FrameHeader { schema: SCHEMA_VERSION + 1, ..header(1, 16, 16, 16) };
    assert_eq!(
        old.validate(256).unwrap_err().to_string(),
        format!(
            "shared-memory schema mismatch: this process speaks version {SCHEMA_VERSION}, the peer version {}; rebuild both from the same ravs",
            SCHEMA_VERSION + 1
        )
    );
}

#[test]
fn untrusted_enums_are_checked() {
    let s = RobotState {
        schema: SCHEMA_VERSION,
        mode: 9,
        sequence: 0,
        time_ns: 0,
        joint_positions: [0.0; JOINTS],
        joint_velocities: [0.0; JOINTS],
        servo_error_px: 0.0,
        feature_frame_sequence: 0,
        feature_age_ns: 0,
        faults: faults::STALE_FEATURES,
        ..RobotState::disabled([0.0; JOINTS])
    };
    assert_eq!(s.mode().unwrap_err(), SchemaError::BadValue { field: "robot mode", value: 9 });
    assert_eq!(RobotState { mode: 3, ..s }.mode(), Ok(Mode::Servo));
    assert_eq!(RobotState::disabled([0.0; JOINTS]).mode(), Ok(Mode::Disabled));
    for m in 1..=6 {
        assert_eq!(Mode::from_u32(m).unwrap() as u32, m);
    }
    assert!(Mode::from_u32(0).is_err() && Mode::from_u32(7).is_err());
    let c = OperatorCommand { kind: 6, ..OperatorCommand::new(CommandKind::Enable, 1) };
    assert_eq!(c.kind(), Ok(CommandKind::Reset));
    assert!(OperatorCommand { kind: 0, ..c }.kind().is_err());
    assert!(OperatorCommand { kind: 12, ..c }.kind().is_err());
    for (i, k) in CommandKind::ALL.iter().enumerate() {
        assert_eq!(*k as usize, i + 1, "{k:?}");
        assert_eq!(CommandKind::from_u32(*k as u32), Ok(*k));
    }
    assert_eq!(
        OperatorCommand { jog_frame: 2, ..c }.jog_frame().unwrap_err().to_string(),
        "jog frame = 2 is not a valid value"
    );
    for (i, f) in Refusal::ALL.iter().enumerate() {
        assert_eq!(Refusal::from_u32(i as u32 + 1), Some(*f));
    }
    assert_eq!(Refusal::from_u32(0), None);
    assert_eq!(Refusal::from_u32(Refusal::ALL.len() as u32 + 1), None);
}

#[test]
fn every_name_an_operator_reads_is_distinct() {
    fn distinct(names: impl Iterator<Item = &'static str>) -> bool {
        let names: Vec<_> = names.collect();
        let set: std::collections::BTreeSet<_> = names.iter().collect();
        set.len() == names.len() && names.iter().all(|n| !n.is_empty())
    }
    assert!(distinct(Refusal::ALL.iter().map(|f| f.name())));
    assert!(distinct(Mode::ALL.iter().map(|m| m.name())));
    assert!(distinct(CommandKind::ALL.iter().map(|k| k.name())));
}

#[test]
fn command_results_carry_their_reason_cut_to_fit() {
    let r = CommandResult::new(3, 42, Some(Refusal::NotEnabled), format_args!("not enabled: send {} first", "enable"));
    assert!(!r.accepted());
    assert_eq!((r.kind, r.sequence, r.reason()), (3, 42, "not enabled: send enable first"));
    let ok = CommandResult::new(1, 7, None, format_args!(""));
    assert!(ok.accepted() && ok.reason().is_empty());
    // A reason longer than the field is cut at a character boundary, never mid-character.
    let long = "é".repeat(REASON_BYTES);
    let r = CommandResult::new(1, 1, Some(Refusal::OutOfRange), format_args!("{long}"));
    assert_eq!(r.reason().len(), REASON_BYTES);
    assert_eq!(r.reason(), &long[..REASON_BYTES]);
    let r = CommandResult::new(1, 1, Some(Refusal::OutOfRange), format_args!("x{long}"));
    assert_eq!(r.reason().len(), REASON_BYTES - 1, "a 2-byte character does not fit in the last byte");
    // A garbled length from a peer is clamped, and bad UTF-8 reads as empty.
    let bad = CommandResult { reason_len: 9999, reason: [0xff; REASON_BYTES], ..r };
    assert_eq!(bad.reason(), "");
}

#[test]
fn feature_sets_and_frames_travel_through_iceoryx2() {
    set_log_level(LogLevel::Error);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = format!("ravs-test/{}/features", std::process::id());
    let service = node
        .service_builder(&name.as_str().try_into().unwrap())
        .publish_subscribe::<FeatureSet>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    let mut set = FeatureSet {
        schema: SCHEMA_VERSION,
        corner_count: 3,
        frame_sequence: 42,
        times: StageTimestamps { capture_ns: 10, received_ns: 20, edges_ns: 30, corners_ns: 40, published_ns: 50 },
        threshold_low: 64,
        threshold_high: 384,
        chain_count: 2,
        closed_chain_count: 1,
        edge_pixel_count: 100,
        edge_point_count: 2,
        frames_dropped: 0,
        frames_rejected: 0,
        frames_processed: 7,
        camera_frames_lost: 3,
        corners: [CornerSample::default(); MAX_CORNERS],
        edge_points: [EdgePointSample::default(); MAX_EDGE_POINTS],
    };
    set.corners[2] = CornerSample { x: 1.5, y: 2.5, response: 9.0 };
    set.edge_points[1] = EdgePointSample { x: 3.25, y: 4.75 };
    publisher.send_copy(set).unwrap();
    let got = subscriber.receive().unwrap().expect("one sample");
    check_schema(got.schema).unwrap();
    assert_eq!(*got, set);
    assert_eq!(got.corners()[2].x, 1.5);
    assert_eq!(got.edge_points().len(), 2);

    let frames = format!("ravs-test/{}/frames", std::process::id());
    let service = node
        .service_builder(&frames.as_str().try_into().unwrap())
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().initial_max_slice_len(64 * 48).create().unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    let sample = publisher.loan_slice_uninit(64 * 48).unwrap();
    let mut sample = sample.write_from_fn(|i| (i % 251) as u8);
    *sample.user_header_mut() = header(1, 64, 48, 64);
    sample.send().unwrap();
    let got = subscriber.receive().unwrap().expect("one frame");
    assert_eq!(got.user_header().validate(got.payload().len()), Ok(PixelFormat::Grey8));
    assert!(got.payload().iter().enumerate().all(|(i, &v)| v == (i % 251) as u8));
}

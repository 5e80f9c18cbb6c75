//! Every parser of outside input, attacked with arbitrary input: a value or an error, never a
//! panic, never a non-finite sample.

use limbfuse_io::config::parse_config;
use limbfuse_io::exercise::parse_exercise;
use limbfuse_io::serial::line::{Line, LineParser, StreamConfig};
use limbfuse_io::session::{SessionHeader, SessionRecord, parse_session};
use limbfuse_io::slimevr::{self, TrackerPacket};
use limbfuse_io::table::parse_columns;
use limbfuse_io::udp::{decode_skeleton, encode_skeleton};
use proptest::prelude::*;

/// A fixed seed: the same cases on every run and every machine (tests here are deterministic);
/// raise `PROPTEST_CASES` or change the seed locally to search further.
fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x1150_f05e),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Lines that look almost right: numbers, separators, labels, NaN and infinity spelled many ways.
fn line_like() -> impl Strategy<Value = String> {
    let token = prop_oneof![
        any::<i32>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| v.to_string()),
        Just("nan".to_string()),
        Just("NaN".to_string()),
        Just("-inf".to_string()),
        Just("infinity".to_string()),
        Just("1e999".to_string()),
        Just("a/g:".to_string()),
        Just("# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250".to_string()),
        "[a-z:#=_ ]{0,8}",
    ];
    prop::collection::vec(token, 0..12).prop_flat_map(|tokens| {
        prop_oneof![Just(","), Just("\t"), Just(" "), Just(";")]
            .prop_map(move |sep| tokens.join(sep))
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn serial_lines_never_panic_or_yield_non_finite(lines in prop::collection::vec(prop_oneof![line_like(), any::<String>()], 1..20)) {
        let mut parser = LineParser::new(StreamConfig::default());
        for line in &lines {
            if let Line::Sample(s) = parser.parse(line) {
                prop_assert!(s.accel.is_finite() && s.gyro.is_finite());
                prop_assert!(s.device_time_s.is_none_or(f64::is_finite));
                prop_assert!(s.temperature_c.is_none_or(f32::is_finite));
            }
        }
    }

    #[test]
    fn arbitrary_datagrams_decode_or_fail(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_skeleton(&bytes);
    }

    #[test]
    fn a_valid_datagram_with_any_corruption_never_panics(
        body in any::<u32>(), t in any::<f64>(), at in 0usize..296, byte in any::<u8>(), cut in 0usize..297
    ) {
        let frame = limbfuse::SkeletonFrame::empty(t, body);
        let mut bytes = encode_skeleton(&frame, Some([0.0, 1.0, 0.0, 1.0]));
        bytes[at] = byte;
        bytes.truncate(cut);
        let _ = decode_skeleton(&bytes);
    }

    #[test]
    fn arbitrary_configs_parse_or_name_a_place(text in prop_oneof![any::<String>(), "[(){}\\[\\]:,a-z_0-9. \\n\"/*-]{0,200}"]) {
        if let Err(e) = parse_config(&text, "fuzz.ron") {
            prop_assert!(e.to_string().starts_with("fuzz.ron"));
        }
    }

    #[test]
    fn arbitrary_exercises_parse_or_name_a_place(text in prop_oneof![any::<String>(), "[(){}\\[\\]:,a-zA-Z_0-9. \\n\"/*-]{0,200}"]) {
        match parse_exercise(&text, "fuzz.ron") {
            Err(e) => prop_assert!(e.to_string().starts_with("fuzz.ron")),
            Ok(exercise) => prop_assert!(exercise.validate().is_ok()),
        }
    }

    #[test]
    fn arbitrary_tables_parse_or_fail(text in "[a-z_,0-9.\\-\\n#e ]{0,300}") {
        let _ = parse_columns(&text, "fuzz.csv", &["a", "b"]);
    }

    #[test]
    fn arbitrary_session_text_parses_or_fails(text in any::<String>()) {
        let _ = parse_session(&text, "fuzz.session");
    }

    #[test]
    fn a_session_cut_anywhere_keeps_its_complete_records(cut in 0usize..4000, garbage in any::<String>()) {
        let header = SessionHeader::new("fuzz", limbfuse::ImuPlacement::both_arms(), limbfuse::LimbFuseConfig::default());
        let mut text = ron::to_string(&header).unwrap() + "\n";
        let header_len = text.len();
        for i in 0..10 {
            let sample = limbfuse::ImuSample {
                timestamp: i as f64 * 0.01,
                device_id: 0,
                accel: limbfuse::glam::Vec3::new(0.0, 0.0, 9.81),
                gyro: limbfuse::glam::Vec3::ZERO,
                temperature_c: Some(25.0),
            };
            text += &ron::to_string(&SessionRecord::Imu(sample)).unwrap();
            text.push('\n');
        }
        let cut = header_len + cut % (text.len() - header_len + 1);
        let partial = &text.as_bytes()[..cut];
        let complete = partial[header_len..].iter().filter(|&&b| b == b'\n').count();
        let session = parse_session(&String::from_utf8_lossy(partial), "cut").unwrap();
        prop_assert!(session.events.len() == complete || session.events.len() == complete + 1);
        // Garbage appended after a complete file is the cut-off last line, at worst.
        let with_garbage = format!("{text}{}", garbage.replace('\n', " "));
        let session = parse_session(&with_garbage, "garbage").unwrap();
        prop_assert_eq!(session.events.len(), 10);
    }

    #[test]
    fn slimevr_datagrams_of_any_bytes_parse_or_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let _ = slimevr::parse(&bytes);
    }

    #[test]
    fn slimevr_packets_with_a_real_header_and_any_payload_never_panic(
        ty in prop_oneof![0u32..30, Just(100u32), any::<u32>()],
        number in any::<u64>(),
        payload in proptest::collection::vec(any::<u8>(), 0..60),
    ) {
        let mut datagram = ty.to_be_bytes().to_vec();
        datagram.extend_from_slice(&number.to_be_bytes());
        datagram.extend_from_slice(&payload);
        if let Ok((n, _)) = slimevr::parse_numbered(&datagram) {
            prop_assert_eq!(n, number);
        }
    }

    #[test]
    fn slimevr_rotations_round_trip_exactly(
        sensor_id in any::<u8>(),
        xyzw in proptest::array::uniform4(-1.0f32..1.0),
        accuracy in any::<u8>(),
        number in any::<u64>(),
        firmware in "[ -~]{0,40}",
        mac in any::<[u8; 6]>(),
    ) {
        let packet = TrackerPacket::Rotation {
            sensor_id,
            kind: slimevr::RotationKind::Normal,
            rotation: limbfuse::glam::Quat::from_array(xyzw),
            accuracy,
        };
        prop_assert_eq!(slimevr::parse_numbered(&slimevr::encode(number, &packet)), Ok((number, packet)));
        let handshake = TrackerPacket::Handshake(slimevr::Handshake {
            board: 1,
            imu: 2,
            mcu: 3,
            protocol_version: 4,
            firmware,
            mac: Some(slimevr::MacAddress(mac)).filter(|m| m.0 != [0; 6]),
        });
        prop_assert_eq!(slimevr::parse(&slimevr::encode(0, &handshake)), Ok(handshake));
    }
}

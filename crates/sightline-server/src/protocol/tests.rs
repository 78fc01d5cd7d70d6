use super::*;
use sightline_geometry::{RigidTransform, Vector3};
use std::collections::BTreeMap;

fn ok(line: &str) -> Request {
    match parse_request(line.as_bytes()) {
        Ok(request) => request,
        Err(e) => panic!("{line:?} should parse, got {e}"),
    }
}

fn one(kind: Option<&str>, id: u32) -> Target {
    Target::One { kind: kind.map(str::to_string), id }
}

#[test]
fn every_request_kind_parses() {
    let locate = |task, target, next| Command::Locate { task, target, next };
    let table: Vec<(&str, Option<u32>, Command)> = vec![
        ("PING", None, Command::Ping),
        ("ping", None, Command::Ping),
        ("1 PING", Some(1), Command::Ping),
        ("2 STATUS", Some(2), Command::Status),
        ("3 HELP", Some(3), Command::Help),
        ("4 QUIT", Some(4), Command::Quit),
        ("BYE", None, Command::Quit),
        ("5 FORMAT kuka", Some(5), Command::Format(PoseFormat::Kuka)),
        ("format ROS", None, Command::Format(PoseFormat::Ros)),
        ("6 AUTH s3cret", Some(6), Command::Auth("s3cret".into())),
        ("17 LOCATE labware 8", Some(17), locate(Task::Locate, one(Some("labware"), 8), false)),
        ("17 locate Labware 8 next", Some(17), locate(Task::Locate, one(Some("labware"), 8), true)),
        ("18 GRASP labware 2", Some(18), locate(Task::Grasp, one(Some("labware"), 2), false)),
        ("19 GRASP 2", Some(19), locate(Task::Grasp, one(None, 2), false)),
        ("20 PLACE holder 3 NEXT", Some(20), locate(Task::Place, one(Some("holder"), 3), true)),
        ("21 PLACE 3", Some(21), locate(Task::Place, one(None, 3), false)),
        ("  22\tLOCATE  part-a 0  \r", Some(22), locate(Task::Locate, one(Some("part-a"), 0), false)),
        ("4294967295 PING", Some(u32::MAX), Command::Ping),
    ];
    for (line, seq, command) in table {
        let request = ok(line);
        assert_eq!(request, Request { seq: seq.map(Seq::from), mode: Mode::Text, command }, "{line:?}");
    }
}

#[test]
fn json_requests_parse() {
    let table: Vec<(&str, Option<u32>, Command)> = vec![
        (r#"{"cmd":"ping"}"#, None, Command::Ping),
        (r#"{"seq":7,"cmd":"status"}"#, Some(7), Command::Status),
        (r#"{"seq":8,"cmd":"format","format":"ur"}"#, Some(8), Command::Format(PoseFormat::Ur)),
        (r#"{"cmd":"auth","token":"t"}"#, None, Command::Auth("t".into())),
        (
            r#"{"seq":9,"cmd":"locate","kind":"labware","id":8,"next":true}"#,
            Some(9),
            Command::Locate { task: Task::Locate, target: one(Some("labware"), 8), next: true },
        ),
        (
            r#" {"cmd":"locate","kind":"holder"}"#,
            None,
            Command::Locate { task: Task::Locate, target: Target::Kind("holder".into()), next: false },
        ),
        (r#"{"cmd":"LOCATE"}"#, None, Command::Locate { task: Task::Locate, target: Target::All, next: false }),
        (r#"{"cmd":"place","id":3}"#, None, Command::Locate { task: Task::Place, target: one(None, 3), next: false }),
    ];
    for (line, seq, command) in table {
        assert_eq!(ok(line), Request { seq: seq.map(Seq::from), mode: Mode::Json, command }, "{line:?}");
    }
}

#[test]
fn malformed_lines_have_their_codes() {
    let huge = format!("1 LOCATE labware {}", "9".repeat(MAX_LINE));
    let at_limit = format!("PING{}", " ".repeat(MAX_LINE - 4));
    assert_eq!(ok(&at_limit).command, Command::Ping);
    let table: Vec<(&[u8], Option<u32>, ErrorCode)> = vec![
        (b"", None, ErrorCode::Empty),
        (b"   \r", None, ErrorCode::Empty),
        (b"12", Some(12), ErrorCode::Empty),
        (b"\x00\x01\x02\xff", None, ErrorCode::BadLine),
        (b"PING\x1b[A", None, ErrorCode::BadLine),
        ("LOCATE étiquette 1".as_bytes(), None, ErrorCode::BadLine),
        (huge.as_bytes(), None, ErrorCode::LineTooLong),
        (b"99999999999 PING", None, ErrorCode::BadSeq),
        (b"5 FLY labware 8", Some(5), ErrorCode::UnknownCommand),
        (b"5 -1 PING", Some(5), ErrorCode::UnknownCommand),
        (b"6 LOCATE", Some(6), ErrorCode::MissingArg),
        (b"6 LOCATE labware", Some(6), ErrorCode::MissingArg),
        (b"6 GRASP", Some(6), ErrorCode::MissingArg),
        (b"6 PLACE holder", Some(6), ErrorCode::MissingArg),
        (b"6 FORMAT", Some(6), ErrorCode::MissingArg),
        (b"6 AUTH", Some(6), ErrorCode::MissingArg),
        (b"7 LOCATE labware eight", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE labware -1", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE labware 1.5", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE labware 99999999999", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE 8", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE lab@ware 8", Some(7), ErrorCode::BadArg),
        (b"7 LOCATE labware 8 NOW", Some(7), ErrorCode::BadArg),
        (b"7 FORMAT yaskawa", Some(7), ErrorCode::BadArg),
        (b"7 FORMAT abb kuka", Some(7), ErrorCode::BadArg),
        (b"7 PING extra", Some(7), ErrorCode::BadArg),
        (b"{", None, ErrorCode::BadJson),
        (br#"{"seq":4,"cmd":"ping","x":1}"#, Some(4), ErrorCode::BadJson),
        (br#"{"seq":4,"cmd":"locate","id":"8"}"#, Some(4), ErrorCode::BadJson),
        (br#"{"seq":4,"cmd":"fly"}"#, Some(4), ErrorCode::UnknownCommand),
        (br#"{"seq":4,"cmd":"grasp","kind":"labware"}"#, Some(4), ErrorCode::MissingArg),
        (br#"{"seq":4,"cmd":"format","format":"x"}"#, Some(4), ErrorCode::BadArg),
    ];
    for (line, seq, code) in table {
        match parse_request(line) {
            Ok(request) => panic!("{:?} parsed as {request:?}", String::from_utf8_lossy(line)),
            Err(e) => {
                assert_eq!((e.seq, e.code), (seq.map(Seq::from), code), "{:?}: {e}", String::from_utf8_lossy(line));
                let reply = format_reply(e.seq, e.mode, &e.reply(), PoseFormat::Abb);
                assert!(reply.is_ascii() && !reply.contains('\n'), "{reply:?}");
                assert!(reply.len() < 400, "reply too long: {reply:?}");
            }
        }
    }
}

fn target(pose: Option<RigidTransform>) -> TargetReport {
    TargetReport {
        id: 8,
        kind: "labware".into(),
        state: "found".into(),
        actionable: pose.is_some(),
        reason: "mark matched: 41 inliers, tilt 1.2°".into(),
        score: 0.9712,
        polygon_px: vec![[1.0, 2.0], [3.0, 4.0], [5.0, 1.0]],
        centre_px: Some([3.0, 2.3]),
        pose,
        approach_pose: None,
        details: BTreeMap::from([("inliers".to_string(), 41.0)]),
    }
}

fn located(pose: Option<RigidTransform>) -> Reply {
    Reply::Located(Located {
        task: Task::Locate,
        frame_index: 42,
        frame_age_ms: 130.6,
        recognition_ms: 12.34,
        cached: false,
        targets: vec![target(pose)],
        timings_ms: vec![("detect".into(), 10.0), ("total".into(), 12.34)],
    })
}

#[test]
fn replies_format_as_documented() {
    let pose = RigidTransform::from_translation(Vector3::new(0.4123, -0.0831, 0.12));
    let status = StatusInfo {
        task: "labware".into(),
        source: "replay of /data/scene 1".into(),
        frame_index: Some(3),
        frame_age_ms: Some(12.4),
        frames: 4,
        clients: 2,
        requests: 10,
        locates: 3,
        audit_errors: 1,
        format: PoseFormat::Abb,
        source_error: None,
    };
    let table: Vec<(Option<u32>, Reply, PoseFormat, &str)> = vec![
        (Some(1), Reply::Pong, PoseFormat::Abb, "1 OK PONG"),
        (None, Reply::Pong, PoseFormat::Abb, "OK PONG"),
        (Some(2), Reply::Format(PoseFormat::Kuka), PoseFormat::Kuka, "2 OK FORMAT kuka"),
        (Some(3), Reply::Auth, PoseFormat::Abb, "3 OK AUTH"),
        (Some(4), Reply::Bye, PoseFormat::Abb, "4 OK BYE"),
        (None, Reply::Help, PoseFormat::Abb, "OK HELP PING STATUS FORMAT AUTH LOCATE GRASP PLACE HELP QUIT"),
        (
            Some(5),
            Reply::Status(status),
            PoseFormat::Abb,
            "5 OK STATUS task=labware frame=3 frame_age_ms=12 frames=4 clients=2 requests=10 locates=3 audit_errors=1 \
             format=abb source=replay_of_/data/scene_1",
        ),
        (
            Some(17),
            located(Some(pose)),
            PoseFormat::Abb,
            "17 OK LOCATE labware 8 found 1 0.971 abb 412.30 -83.10 120.00 1.000000 0.000000 0.000000 0.000000 12.3 42 131 \
             mark matched: 41 inliers, tilt 1.2?",
        ),
        (
            Some(17),
            located(Some(pose)),
            PoseFormat::Ur,
            "17 OK LOCATE labware 8 found 1 0.971 ur 0.41230 -0.08310 0.12000 0.000000 0.000000 0.000000 12.3 42 131 \
             mark matched: 41 inliers, tilt 1.2?",
        ),
        (
            Some(18),
            located(None),
            PoseFormat::Kuka,
            "18 OK LOCATE labware 8 found 0 0.971 kuka - - - - - - 12.3 42 131 mark matched: 41 inliers, tilt 1.2?",
        ),
        (
            Some(9),
            Reply::Error { code: ErrorCode::NoFrame, message: "no frame yet".into() },
            PoseFormat::Abb,
            "9 ERR NO_FRAME no frame yet",
        ),
        (None, Reply::Error { code: ErrorCode::Empty, message: String::new() }, PoseFormat::Abb, "ERR EMPTY"),
    ];
    for (seq, reply, format, expected) in table {
        assert_eq!(format_reply(seq.map(Seq::from), Mode::Text, &reply, format), expected);
    }
}

#[test]
fn json_replies_carry_seq_pose_and_stay_ascii() {
    let pose = RigidTransform::from_translation(Vector3::new(0.5, 0.0, 0.25));
    let line = format_reply(Some(Seq::from(17)), Mode::Json, &located(Some(pose)), PoseFormat::Ros);
    assert!(line.is_ascii() && !line.contains('\n'), "{line}");
    let value: serde_json::Value = serde_json::from_str(&line).expect("reply is JSON");
    assert_eq!(value["seq"], 17);
    assert_eq!(value["ok"], true);
    assert_eq!(value["cmd"], "locate");
    assert_eq!(value["frame_index"], 42);
    assert_eq!(value["frame_age_ms"], 130.6);
    assert_eq!(value["format"], "ros");
    let t = &value["targets"][0];
    assert_eq!(t["id"], 8);
    assert_eq!(t["state"], "found");
    assert_eq!(t["reason"], "mark matched: 41 inliers, tilt 1.2°");
    assert_eq!(t["pose_encoded"], serde_json::json!([0.5, 0.0, 0.25, 0.0, 0.0, 0.0, 1.0]));
    assert_eq!(value["timings_ms"]["total"], 12.34);

    let error =
        format_reply(None, Mode::Json, &Reply::Error { code: ErrorCode::BadArg, message: "x".into() }, PoseFormat::Abb);
    assert_eq!(error, r#"{"code":"BAD_ARG","message":"x","ok":false}"#);
}

#[test]
fn error_codes_are_distinct_and_upper_case() {
    let names: std::collections::BTreeSet<_> = ErrorCode::ALL.iter().map(ErrorCode::as_str).collect();
    assert_eq!(names.len(), ErrorCode::ALL.len());
    for code in ErrorCode::ALL {
        assert!(code.as_str().bytes().all(|b| b.is_ascii_uppercase() || b == b'_'));
        let json = serde_json::to_string(&code).expect("serializes");
        assert_eq!(json, format!("\"{}\"", code.as_str()));
    }
}

proptest::proptest! {
    #[test]
    fn parser_never_panics_and_replies_are_one_ascii_line(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..300)) {
        let reply = match parse_request(&bytes) {
            Ok(request) => format_reply(request.seq, request.mode, &Reply::Pong, PoseFormat::Abb),
            Err(e) => format_reply(e.seq, e.mode, &e.reply(), PoseFormat::Abb),
        };
        proptest::prop_assert!(reply.is_ascii() && !reply.contains('\n') && !reply.contains('\r'));
    }

    #[test]
    fn sequence_numbers_round_trip(seq in proptest::num::u32::ANY, id in proptest::num::u32::ANY) {
        let request = parse_request(format!("{seq} LOCATE labware {id}").as_bytes());
        proptest::prop_assert_eq!(request.map(|r| (r.seq, r.command)), Ok((Some(Seq::from(seq)), Command::Locate {
            task: Task::Locate, target: Target::One { kind: Some("labware".into()), id }, next: false
        })));
    }
}

#[test]
fn a_sequence_number_is_echoed_as_written() {
    for (line, echoed) in [("007 PING", "007 OK PONG"), ("0 PING", "0 OK PONG"), ("42 PING", "42 OK PONG")] {
        let request = parse_request(line.as_bytes()).unwrap();
        assert_eq!(format_reply(request.seq, request.mode, &Reply::Pong, PoseFormat::Abb), echoed);
    }
    let error = parse_request(b"0042 FROB").unwrap_err();
    assert!(format_reply(error.seq, error.mode, &error.reply(), PoseFormat::Abb).starts_with("0042 ERR"));
}

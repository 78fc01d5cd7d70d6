//! The server over real loopback sockets: every request kind in both modes, malformed lines,
//! concurrency with sequence-number matching, faults, auth, limits, the audit log, the
//! dashboard's HTTP endpoints.

use crate::common::*;
use sightline_scene::StillFrame;
use sightline_server::{ServerConfig, ServerError, bench_clients};
use std::time::Duration;

#[tokio::test]
async fn every_text_request_kind_is_answered() {
    let locator = FakeLocator::new(Duration::ZERO);
    let server = start(config(), stream_source(Duration::from_millis(20)), locator.clone()).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    assert_eq!(c.ask("1 PING").await, "1 OK PONG");
    assert_eq!(c.ask("PING").await, "OK PONG");
    assert_eq!(c.ask("2 HELP").await, "2 OK HELP PING STATUS FORMAT AUTH LOCATE GRASP PLACE HELP QUIT");
    wait_for_frame(&mut c).await;
    let status = c.ask("3 STATUS").await;
    assert!(status.starts_with("3 OK STATUS task=fake frame="), "{status}");
    assert!(status.contains(" clients=1 ") && status.contains(" format=abb "), "{status}");

    let reply = c.ask("17 LOCATE labware 8").await;
    let fields: Vec<&str> = reply.split(' ').collect();
    // seq OK LOCATE kind id state actionable score format 7 values ms frame reason...
    assert_eq!(&fields[..9], ["17", "OK", "LOCATE", "labware", "8", "found", "1", "0.900", "abb"], "{reply}");
    assert_eq!(&fields[9..12], ["800.00", fields[10], "500.00"], "{reply}");
    assert_eq!(&fields[12..16], ["1.000000", "0.000000", "0.000000", "0.000000"], "{reply}");
    let ms: f64 = fields[16].parse().expect("recognition ms");
    assert!(ms >= 0.0);
    let frame: usize = fields[17].parse().expect("frame index");
    assert!(reply.ends_with(&format!("fake labware 8 on frame {frame}")), "{reply}");

    for (format, values) in [("kuka", 6), ("fanuc", 6), ("ur", 6), ("ros", 7), ("abb", 7)] {
        assert_eq!(c.ask(&format!("4 FORMAT {format}")).await, format!("4 OK FORMAT {format}"));
        let reply = c.ask("5 LOCATE holder 2").await;
        let fields: Vec<&str> = reply.split(' ').collect();
        assert_eq!(fields[8], format, "{reply}");
        assert!(fields[9..9 + values].iter().all(|v| v.parse::<f64>().is_ok()), "{reply}");
        assert!(fields[9 + values].parse::<f64>().is_ok(), "ms after {values} values: {reply}");
    }

    let grasp = c.ask("6 GRASP 3").await;
    assert!(grasp.starts_with("6 OK GRASP labware 3 found 1 "), "{grasp}");
    let place = c.ask("7 PLACE 4").await;
    assert!(place.starts_with("7 OK PLACE holder 4 found 1 "), "{place}");
    let place = c.ask("8 place holder 5 next").await;
    let next_frame: usize = place.split(' ').nth(17).and_then(|f| f.parse().ok()).expect("frame index");
    assert!(next_frame > frame, "NEXT waits for a newer frame: {place}");
    assert_eq!(c.ask("9 GRASP labware 7").await, "9 ERR NOT_ACTIONABLE labware 7 tilted: tilt 31.0 deg > 10");
    let tilted = c.ask("10 LOCATE labware 7").await;
    assert!(tilted.starts_with("10 OK LOCATE labware 7 tilted 0 "), "{tilted}");
    assert!(c.ask("11 LOCATE sprocket 1").await.starts_with("11 ERR UNKNOWN_TARGET unknown target kind"));
    assert!(c.ask("12 LOCATE labware 99").await.starts_with("12 ERR UNKNOWN_TARGET unknown labware id 99"));
    assert_eq!(c.ask("13 QUIT").await, "13 OK BYE");
    assert_eq!(c.line().await, None, "QUIT closes the connection");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn json_lines_share_the_port() {
    let server = start(config(), stream_source(Duration::from_millis(20)), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut c).await;
    let json = |line: &str| serde_json::from_str::<serde_json::Value>(line).expect("JSON reply");
    let v = json(&c.ask(r#"{"seq":1,"cmd":"ping"}"#).await);
    assert_eq!((v["seq"].as_u64(), v["ok"].as_bool()), (Some(1), Some(true)));
    let v = json(&c.ask(r#"{"seq":2,"cmd":"format","format":"ros"}"#).await);
    assert_eq!(v["format"], "ros");
    let v = json(&c.ask(r#"{"seq":3,"cmd":"locate","kind":"labware","id":2}"#).await);
    assert_eq!(v["cmd"], "locate");
    assert_eq!(v["targets"][0]["id"], 2);
    assert_eq!(v["targets"][0]["pose_encoded"].as_array().map(Vec::len), Some(7), "{v}");
    assert!(v["targets"][0]["pose"]["translation"].is_array(), "full pose too: {v}");
    assert_eq!(v["timings_ms"]["total"], 2.0);
    let v = json(&c.ask(r#"{"seq":4,"cmd":"locate","kind":"holder"}"#).await);
    assert_eq!(v["targets"].as_array().map(Vec::len), Some(8));
    let v = json(&c.ask(r#"{"seq":5,"cmd":"locate"}"#).await);
    assert_eq!(v["targets"].as_array().map(Vec::len), Some(16));
    let v = json(&c.ask(r#"{"seq":6,"cmd":"status"}"#).await);
    assert_eq!(v["status"]["task"], "fake");
    let v = json(&c.ask(r#"{"seq":7,"cmd":"grasp","kind":"labware","id":7}"#).await);
    assert_eq!((v["ok"].as_bool(), v["code"].as_str()), (Some(false), Some("NOT_ACTIONABLE")));
    let v = json(&c.ask(r#"{"seq":8,"cmd":"jump"}"#).await);
    assert_eq!((v["seq"].as_u64(), v["code"].as_str()), (Some(8), Some("UNKNOWN_COMMAND")));
    // Text and JSON interleave on one connection; the format set by JSON holds for text.
    let text = c.ask("9 LOCATE labware 1").await;
    assert!(text.starts_with("9 OK LOCATE labware 1 found 1 0.900 ros "), "{text}");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn malformed_lines_get_their_error_code_and_the_connection_goes_on() {
    let server = start(config(), stream_source(Duration::from_millis(20)), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    let huge = format!("1 LOCATE labware {}\n", "8".repeat(5000));
    let table: Vec<(Vec<u8>, &str)> = vec![
        (b"\n".to_vec(), "ERR EMPTY"),
        (b"   \r\n".to_vec(), "ERR EMPTY"),
        (b"\x00\x01\xfe\xff binary\n".to_vec(), "ERR BAD_LINE"),
        (huge.into_bytes(), "ERR LINE_TOO_LONG"),
        (b"3 DANCE\n".to_vec(), "3 ERR UNKNOWN_COMMAND"),
        (b"4 LOCATE labware\n".to_vec(), "4 ERR MISSING_ARG"),
        (b"5 LOCATE labware eight\n".to_vec(), "5 ERR BAD_ARG"),
        (b"6 FORMAT yaskawa\n".to_vec(), "6 ERR BAD_ARG"),
        (b"99999999999 PING\n".to_vec(), "ERR BAD_SEQ"),
        (b"{\"seq\":7,\"cmd\":\n".to_vec(), "{\"code\":\"BAD_JSON\""),
    ];
    for (line, expected) in table {
        c.send_raw(&line).await;
        let reply = c.line().await.expect("a reply, not a close");
        assert!(reply.starts_with(expected), "{:?} → {reply:?}", String::from_utf8_lossy(&line[..line.len().min(40)]));
        assert!(reply.is_ascii());
        assert_eq!(c.ask("PING").await, "OK PONG", "still serving after {expected}");
    }
    // Back-to-back requests in one send (as RAPID merges them) get one reply each, in order.
    c.send_raw(b"21 PING\n22 HELP\n23 PING\n").await;
    for seq in [21, 22, 23] {
        assert!(c.line().await.expect("reply").starts_with(&format!("{seq} OK ")));
    }
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn sixty_four_clients_get_their_own_replies() {
    const CLIENTS: usize = 64;
    const REQUESTS: usize = 100;
    let locator = FakeLocator::new(Duration::from_micros(200));
    let server = start(config(), stream_source(Duration::from_millis(5)), locator.clone()).await;
    let addr = server.tcp_addr();
    let mut first = Client::connect(addr).await;
    wait_for_frame(&mut first).await;
    let mut tasks = tokio::task::JoinSet::new();
    for client in 0..CLIENTS {
        tasks.spawn(async move {
            let mut c = Client::connect(addr).await;
            // Requests go out in bursts of 10 (pipelined), each asking something this client
            // alone asks, so a reply given to the wrong client cannot match.
            for burst in 0..REQUESTS / 10 {
                let mut expected = Vec::new();
                let mut lines = String::new();
                for i in 0..10 {
                    let seq = client * 1000 + burst * 10 + i;
                    let (kind, id) = (["labware", "holder"][client % 2], 1 + (client / 2 + i) % 6);
                    lines.push_str(&format!("{seq} LOCATE {kind} {id}\n"));
                    expected.push(format!("{seq} OK LOCATE {kind} {id} found 1 "));
                }
                c.send_raw(lines.as_bytes()).await;
                for prefix in expected {
                    let reply = c.line().await.expect("reply");
                    assert!(reply.starts_with(&prefix), "expected {prefix:?}, got {reply:?}");
                }
            }
            REQUESTS
        });
    }
    let mut answered = 0;
    while let Some(done) = tokio::time::timeout(Duration::from_secs(30), tasks.join_next()).await.expect("in time") {
        answered += done.expect("client task");
    }
    assert_eq!(answered, CLIENTS * REQUESTS);
    let status = first.ask("STATUS").await;
    assert!(status.contains(&format!("clients={}", 1)), "{status}");
    assert!(locator.calls() < CLIENTS * REQUESTS, "the cache served some requests: {} locates", locator.calls());
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn one_locate_serves_every_client_on_the_same_frame() {
    let locator = FakeLocator::new(Duration::from_millis(30));
    let server = start(config(), Box::new(StillFrame::new(tiny_frame(5, true))), locator.clone()).await;
    let addr = server.tcp_addr();
    let mut c = Client::connect(addr).await;
    wait_for_frame(&mut c).await;
    let mut tasks = tokio::task::JoinSet::new();
    for seq in 0..64 {
        tasks.spawn(async move {
            let mut c = Client::connect(addr).await;
            c.ask(&format!("{seq} LOCATE labware 3")).await
        });
    }
    while let Some(reply) = tasks.join_next().await {
        let reply = reply.expect("client task");
        assert!(reply.contains(" OK LOCATE labware 3 found 1 "), "{reply}");
    }
    assert_eq!(locator.calls(), 1, "64 identical requests on one frame cost one locate");
    let json: serde_json::Value =
        serde_json::from_str(&c.ask(r#"{"cmd":"locate","kind":"labware","id":3}"#).await).expect("JSON");
    assert_eq!(json["cached"], true);
    // A replay played once keeps its last frame; NEXT then times out.
    assert!(c.ask("1 LOCATE labware 3 NEXT").await.starts_with("1 ERR TIMEOUT"));
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn one_background_locate_answers_every_target_of_a_frame() {
    let locator = FakeLocator::new(Duration::from_millis(50));
    let server = start(config(), Box::new(StillFrame::new(tiny_frame(4, true))), locator.clone()).await;
    let addr = server.tcp_addr();
    let mut c = Client::connect(addr).await;
    wait_for_frame(&mut c).await;
    let mut tasks = tokio::task::JoinSet::new();
    let targets = KINDS.iter().flat_map(|&kind| (1..=8u32).map(move |id| (kind, id)));
    for (seq, (kind, id)) in targets.enumerate() {
        tasks.spawn(async move {
            let mut c = Client::connect(addr).await;
            let request = format!(r#"{{"seq":{seq},"cmd":"locate","kind":"{kind}","id":{id}}}"#);
            (kind, id, c.ask(&request).await)
        });
    }
    let mut ran_itself = 0;
    while let Some(done) = tasks.join_next().await {
        let (kind, id, reply) = done.expect("client task");
        let v: serde_json::Value = serde_json::from_str(&reply).expect("JSON reply");
        assert_eq!((v["targets"][0]["kind"].as_str(), v["targets"][0]["id"].as_u64()), (Some(kind), Some(id.into())));
        assert_eq!(v["frame_index"], 4, "{v}");
        assert!(v["frame_age_ms"].as_f64().is_some_and(|age| age >= 0.0), "{v}");
        ran_itself += usize::from(v["cached"] == false);
    }
    // 16 different targets on one frame: one locate of every target, not 16 of one each.
    assert_eq!(locator.calls(), 1);
    assert!(ran_itself <= 1, "only a request that started the frame's locate ran it: {ran_itself}");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn faults_are_answered_and_the_server_keeps_serving() {
    // No frame yet.
    let server = start(config(), Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    assert!(c.ask("1 LOCATE labware 1").await.starts_with("1 ERR NO_FRAME"));
    assert!(c.ask("2 STATUS").await.contains(" frame=- "));
    server.shutdown().await.expect("clean shutdown");

    // A frame without depth: the application says why; GRASP refuses; a strict one errs.
    let server =
        start(config(), Box::new(StillFrame::new(tiny_frame(3, false))), FakeLocator::new(Duration::ZERO)).await;
    let addr = server.tcp_addr();
    let mut c = Client::connect(addr).await;
    wait_for_frame(&mut c).await;
    let reply = c.ask("1 LOCATE labware 2").await;
    assert!(reply.starts_with("1 OK LOCATE labware 2 no_depth 0 0.900 abb - - - - - - - "), "{reply}");
    let fields: Vec<&str> = reply.split(' ').collect();
    // ... recognition_ms frame_index frame_age_ms reason
    assert_eq!(fields[17], "3", "frame index: {reply}");
    assert!(fields[18].parse::<u64>().is_ok(), "frame age in ms: {reply}");
    assert!(reply.ends_with(" frame 3 has no depth image"), "{reply}");
    assert!(c.ask("2 GRASP 2").await.starts_with("2 ERR NOT_ACTIONABLE labware 2 no_depth"));
    assert!(c.ask("3 LOCATE strict 1").await.starts_with("3 ERR BAD_FRAME frame 3: no depth image"));
    // The application panicking is an error reply, not a dead server.
    assert!(c.ask("4 LOCATE panic 1").await.starts_with("4 ERR INTERNAL"));
    assert_eq!(c.ask("5 PING").await, "5 OK PONG");

    // Clients vanishing: mid-request, mid-line, after a huge unterminated line.
    for garbage in [&b"6 LOCATE labware 1 NEXT\n"[..], b"7 LOCATE lab", &[b'z'; 70_000][..]] {
        let mut gone = Client::connect(addr).await;
        gone.send_raw(garbage).await;
        drop(gone);
    }
    let mut endless = Client::connect(addr).await;
    endless.send_raw(&[b'q'; 70_000]).await;
    assert!(endless.line().await.expect("an error before closing").starts_with("ERR LINE_TOO_LONG"));
    assert_eq!(endless.line().await, None, "closed after a line without end");
    let mut c2 = Client::connect(addr).await;
    assert_eq!(c2.ask("8 PING").await, "8 OK PONG");
    assert_eq!(c.ask("9 PING").await, "9 OK PONG");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn idle_clients_are_closed_and_limits_hold() {
    let config = ServerConfig { idle_timeout: Duration::from_millis(200), max_clients: 2, ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let mut a = Client::connect(server.tcp_addr()).await;
    let mut b = Client::connect(server.tcp_addr()).await;
    assert_eq!(a.ask("PING").await, "OK PONG");
    assert_eq!(b.ask("PING").await, "OK PONG");
    let mut c = Client::connect(server.tcp_addr()).await;
    assert!(c.line().await.expect("a refusal").starts_with("ERR BUSY"));
    assert_eq!(c.line().await, None);
    let idle = a.line().await.expect("a notice");
    assert!(idle.starts_with("ERR IDLE_TIMEOUT"), "{idle}");
    assert_eq!(a.line().await, None);
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn a_token_guards_every_command() {
    let dir = tempfile::tempdir().expect("temp dir");
    let audit = dir.path().join("audit.jsonl");
    let config = ServerConfig { token: Some("lab-42-long-enough".into()), audit: Some(audit.clone()), ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    assert!(c.ask("1 PING").await.starts_with("1 ERR AUTH_REQUIRED"));
    assert_eq!(c.ask("2 AUTH lab-42-long-enough").await, "2 OK AUTH");
    assert_eq!(c.ask("3 PING").await, "3 OK PONG");
    let mut d = Client::connect(server.tcp_addr()).await;
    assert!(d.ask("1 AUTH guess").await.starts_with("1 ERR AUTH_FAILED"));
    assert_eq!(d.line().await, None, "a wrong token closes the connection");
    server.shutdown().await.expect("clean shutdown");
    let log = std::fs::read_to_string(&audit).expect("audit file");
    assert!(log.contains(r#""request":"2 AUTH ***""#), "{log}");
    assert!(!log.contains("lab-42-long-enough") && !log.contains("guess"), "tokens stay out of the log: {log}");
}

#[tokio::test]
async fn a_malformed_auth_line_never_shows_the_token() {
    let dir = tempfile::tempdir().expect("temp dir");
    let audit = dir.path().join("audit.jsonl");
    let token = "s3cret-42-s3cret-42";
    let config = ServerConfig { token: Some(token.into()), audit: Some(audit.clone()), http_port: Some(0), ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    for line in [
        format!("1 AUTH {token} x"),
        token.to_string(),
        format!("2 auth {token}\u{1}"),
        format!(r#"{{"seq":3,"cmd":"auth","token":"{token}","x":1}}"#),
        r#"{"seq":4,"cmd":"auth","token":5}"#.to_string(),
        format!("5 LOCATE {token} 1"),
    ] {
        let reply = c.ask(&line).await;
        let refused = reply.contains(" ERR ") || reply.starts_with("ERR") || reply.contains(r#""ok":false"#);
        assert!(refused && !reply.contains(token), "{line:?}: {reply}");
    }
    let http = server.http_addr().expect("dashboard");
    let (_, state) = http_get(http, "/api/state").await;
    assert!(!String::from_utf8_lossy(&state).contains(token), "dashboard state shows the token");
    server.shutdown().await.expect("clean shutdown");
    let log = std::fs::read_to_string(&audit).expect("audit file");
    assert!(!log.contains(token), "the token stays out of the log: {log}");
    assert!(log.contains("***"), "the masked requests are logged: {log}");
}

#[tokio::test]
async fn open_addresses_need_a_token() {
    let config = ServerConfig { bind: "0.0.0.0".parse().expect("address"), ..config() };
    let refused =
        sightline_server::Server::start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO), None).await;
    assert!(matches!(refused, Err(ServerError::InsecureBind { .. })), "{refused:?}");
}

#[tokio::test]
async fn the_audit_log_has_every_request_and_reply() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("audit.jsonl");
    let config = ServerConfig { audit: Some(path.clone()), ..config() };
    let server = start(config, Box::new(StillFrame::new(tiny_frame(9, true))), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut c).await;
    let reply = c.ask("41 GRASP labware 2").await;
    assert_eq!(c.ask("42 BOGUS").await.split(' ').take(3).collect::<Vec<_>>(), ["42", "ERR", "UNKNOWN_COMMAND"]);
    // The record is written before the reply is sent: it is on disk now.
    let text = std::fs::read_to_string(&path).expect("audit file");
    let records: Vec<serde_json::Value> =
        text.lines().map(|l| serde_json::from_str(l).expect("one JSON object per line")).collect();
    assert_eq!(records[0]["event"], "start");
    assert!(records.iter().any(|r| r["event"] == "connect"));
    let grasp = records.iter().find(|r| r["seq"] == 41).expect("the GRASP exchange");
    assert_eq!(grasp["request"], "41 GRASP labware 2");
    assert_eq!(grasp["reply"], reply.as_str());
    assert_eq!(grasp["code"], "OK");
    assert_eq!(grasp["frame_index"], 9);
    assert_eq!(grasp["format"], "abb");
    assert_eq!(grasp["pose"], serde_json::json!([200.0, 9.0, 500.0, 1.0, 0.0, 0.0, 0.0]));
    let bogus = records.iter().find(|r| r["seq"] == 42).expect("the bad exchange");
    assert_eq!(bogus["code"], "UNKNOWN_COMMAND");
    server.shutdown().await.expect("clean shutdown");
    let text = std::fs::read_to_string(&path).expect("audit file");
    assert!(text.lines().last().is_some_and(|l| l.contains("\"stop\"")), "{text}");
}

/// DNS rebinding: a page under another name must not reach the dashboard from a browser on
/// the cell PC.
#[tokio::test]
async fn the_dashboard_answers_only_under_its_own_address() {
    let config = ServerConfig { http_port: Some(0), ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard");
    let status = |host: String| async move {
        http_get_as(http, "/api/state", &host).await.0.lines().next().unwrap_or_default().to_string()
    };
    assert!(status(http.to_string()).await.contains(" 200 "));
    assert!(status(format!("localhost:{}", http.port())).await.contains(" 200 "));
    for host in
        [format!("evil.example:{}", http.port()), "127.0.0.1:1".to_string(), format!("10.1.2.3:{}", http.port())]
    {
        let line = status(host.clone()).await;
        assert!(line.contains(" 421 "), "Host {host}: {line}");
    }
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn the_dashboard_serves_page_state_and_picture() {
    let server =
        start(config(), Box::new(StillFrame::new(tiny_frame(2, true))), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard runs");
    let (head, body) = http_get(http, "/").await;
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert!(String::from_utf8_lossy(&body).contains("<title>sightline</title>"));
    let mut c = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut c).await;
    let (head, body) = http_get(http, "/frame.jpg").await;
    assert!(head.starts_with("HTTP/1.1 200") && head.to_ascii_lowercase().contains("image/jpeg"), "{head}");
    assert_eq!(&body[..2], [0xff, 0xd8], "a JPEG");
    let reply = c.ask("5 LOCATE labware 1").await;
    let (_, body) = http_get(http, "/api/state").await;
    let state: serde_json::Value = serde_json::from_slice(&body).expect("JSON state");
    assert_eq!(state["tcp_addr"], server.tcp_addr().to_string());
    assert_eq!(state["task"], "fake");
    let history = state["history"].as_array().expect("history");
    assert_eq!(history.last().map(|e| &e["reply"]), Some(&serde_json::json!(reply)));
    assert_eq!(state["report"]["targets"][0]["kind"], "labware");
    assert_eq!(state["report"]["overlay"], true);
    assert_eq!(state["clients"].as_array().map(Vec::len), Some(1));
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn the_bench_client_counts_replies() {
    let server =
        start(config(), Box::new(StillFrame::new(tiny_frame(1, true))), FakeLocator::new(Duration::ZERO)).await;
    let mut c = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut c).await;
    let result = bench_clients(server.tcp_addr(), 8, 25, Duration::from_secs(20), "LOCATE labware 1").await;
    assert_eq!((result.requests, result.errors), (200, 0), "{result:?}");
    assert!(result.p50_ms <= result.p99_ms && result.p99_ms <= result.max_ms);
    let bad = bench_clients(server.tcp_addr(), 2, 5, Duration::from_secs(20), "LOCATE labware 99").await;
    assert_eq!((bad.requests, bad.errors), (0, 10), "{bad:?}");
    server.shutdown().await.expect("clean shutdown");
}

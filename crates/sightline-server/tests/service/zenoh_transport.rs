//! The Zenoh transport between two peers on loopback, multicast scouting off: the server
//! listens on `tcp/127.0.0.1:<free port>`, the test's peer connects to it and listens nowhere.

use crate::applications::{sheet_locator, sheet_shot, sheet_source};
use crate::common::*;
use sightline_contract::Locator;
use sightline_scene::FrameSource;
use sightline_server::{Server, ZenohConfig};
use std::sync::Arc;
use std::time::Duration;
use tokio::time::{Instant, timeout};

/// Every wait of these tests ends by then.
const WAIT: Duration = Duration::from_secs(20);

fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("a free loopback port");
    listener.local_addr().expect("its address").port()
}

async fn start_with_zenoh(cell: &str, cost: Duration) -> (Server, zenoh::Session) {
    start_app_with_zenoh(cell, stream_source(Duration::from_millis(20)), FakeLocator::new(cost)).await
}

async fn start_app_with_zenoh(
    cell: &str,
    source: Box<dyn FrameSource>,
    locator: Arc<dyn Locator>,
) -> (Server, zenoh::Session) {
    let port = free_port();
    let zenoh =
        ZenohConfig { cell: cell.to_string(), listen: vec![format!("tcp/127.0.0.1:{port}")], ..ZenohConfig::default() };
    let config = sightline_server::ServerConfig { http_port: None, zenoh: Some(zenoh), ..config() };
    let server = Server::start(config, source, locator, None).await.expect("server starts on loopback");
    // Queries before the first frame would be answered NO_FRAME.
    wait_for_frame(&mut Client::connect(server.tcp_addr()).await).await;
    let mut peer = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("listen/endpoints", "[]".to_string()),
        ("connect/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
    ] {
        peer.insert_json5(key, &value).expect("a valid setting");
    }
    let session = timeout(WAIT, zenoh::open(peer)).await.expect("opens in time").expect("the peer opens");
    (server, session)
}

/// Queries `selector` (with `payload`, if any) until a reply comes: the queryable's
/// declaration takes a moment to reach the peer. `Ok` for a reply, `Err` for an error reply,
/// both as text.
async fn ask(session: &zenoh::Session, selector: &str, payload: Option<&str>) -> Result<String, String> {
    let end = Instant::now() + WAIT;
    while Instant::now() < end {
        let get = session.get(selector).timeout(Duration::from_secs(5));
        let get = match payload {
            Some(payload) => get.payload(payload.to_string()),
            None => get,
        };
        let replies = timeout(WAIT, get).await.expect("query sent in time").expect("query sent");
        if let Ok(Ok(reply)) = timeout(WAIT, replies.recv_async()).await {
            return match reply.result() {
                Ok(sample) => Ok(sample.payload().try_to_string().expect("UTF-8").into_owned()),
                Err(error) => Err(error.payload().try_to_string().expect("UTF-8").into_owned()),
            };
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("no reply to {selector} within {WAIT:?}");
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_locate_query_gets_the_json_reply() {
    let (server, session) = start_with_zenoh("test-a", Duration::ZERO).await;
    // The request line as the payload: text gets the JSON reply too.
    let reply = json(&ask(&session, "sightline/test-a/locate", Some("17 LOCATE labware 8")).await.expect("OK"));
    assert_eq!(
        (reply["seq"].as_u64(), reply["ok"].as_bool(), reply["cmd"].as_str()),
        (Some(17), Some(true), Some("locate"))
    );
    let target = &reply["targets"][0];
    assert_eq!((target["kind"].as_str(), target["id"].as_u64()), (Some("labware"), Some(8)), "{reply}");
    assert_eq!(target["pose_encoded"].as_array().map(Vec::len), Some(7), "ABB pose: {reply}");
    assert_eq!(target["pose_encoded"][0], 800.0, "x of labware 8 in mm: {reply}");
    assert!(reply["frame_index"].is_u64() && reply["frame_age_ms"].as_f64().is_some_and(|a| a >= 0.0), "{reply}");
    // The same request as selector parameters, and as a JSON payload.
    let reply = json(&ask(&session, "sightline/test-a/locate?seq=18;kind=holder;id=3", None).await.expect("OK"));
    assert_eq!((reply["seq"].as_u64(), reply["targets"][0]["id"].as_u64()), (Some(18), Some(3)), "{reply}");
    assert_eq!(reply["targets"][0]["kind"], "holder");
    let reply = json(
        &ask(&session, "sightline/test-a/locate", Some(r#"{"seq":19,"cmd":"locate","kind":"labware"}"#))
            .await
            .expect("OK"),
    );
    assert_eq!(reply["targets"].as_array().map(Vec::len), Some(8), "{reply}");
    // Another cell's key is not answered by this server.
    let other = session.get("sightline/other/locate").timeout(Duration::from_millis(300)).await.expect("sent");
    assert!(timeout(WAIT, other.recv_async()).await.expect("ends in time").is_err(), "no reply from another cell");
    session.close().await.expect("peer closes");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn errors_come_back_as_error_replies_with_their_code() {
    let (server, session) = start_with_zenoh("test-b", Duration::ZERO).await;
    let error = json(&ask(&session, "sightline/test-b/locate", Some("5 LOCATE sprocket 1")).await.expect_err("ERR"));
    assert_eq!((error["seq"].as_u64(), error["ok"].as_bool()), (Some(5), Some(false)), "{error}");
    assert_eq!(error["code"], "UNKNOWN_TARGET", "{error}");
    let error = json(&ask(&session, "sightline/test-b/locate?kind=labware;id=99", None).await.expect_err("ERR"));
    assert_eq!(error["code"], "UNKNOWN_TARGET", "{error}");
    let error = json(&ask(&session, "sightline/test-b/locate?kind=labware;id=eight", None).await.expect_err("ERR"));
    assert_eq!(error["code"], "BAD_JSON", "{error}");
    let error = json(&ask(&session, "sightline/test-b/locate", Some("6 LOCATE labware")).await.expect_err("ERR"));
    assert_eq!((error["seq"].as_u64(), error["code"].as_str()), (Some(6), Some("MISSING_ARG")), "{error}");
    let error = json(&ask(&session, "sightline/test-b/locate?id=1", Some("LOCATE labware 1")).await.expect_err("ERR"));
    assert_eq!(error["code"], "BAD_ARG", "payload and parameters at once: {error}");
    let error = json(&ask(&session, "sightline/test-b/locate", Some("7 GRASP labware 7")).await.expect_err("ERR"));
    assert_eq!(error["code"], "NOT_ACTIONABLE", "{error}");
    session.close().await.expect("peer closes");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_report_is_published_as_a_detection() {
    let (server, session) = start_with_zenoh("test-c", Duration::from_millis(2)).await;
    let subscriber = timeout(WAIT, session.declare_subscriber("sightline/test-c/detections"))
        .await
        .expect("in time")
        .expect("subscribes");
    let mut frames = Vec::new();
    let end = Instant::now() + WAIT;
    // The source makes a frame every 20 ms and each is located in the background: detections
    // follow without any request.
    while frames.len() < 3 {
        let sample = tokio::time::timeout_at(end, subscriber.recv_async())
            .await
            .expect("three detections in time")
            .expect("the subscriber is open");
        assert_eq!(sample.key_expr().as_str(), "sightline/test-c/detections");
        let detection = json(&sample.payload().try_to_string().expect("UTF-8"));
        assert_eq!((detection["ok"].as_bool(), detection["cmd"].as_str()), (Some(true), Some("locate")), "{detection}");
        assert_eq!(detection["targets"].as_array().map(Vec::len), Some(16), "every target: {detection}");
        frames.push(detection["frame_index"].as_u64().expect("frame index"));
    }
    assert!(frames.windows(2).all(|w| w[0] < w[1]), "each detection is of a newer frame: {frames:?}");
    session.close().await.expect("peer closes");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sheet_answers_zenoh_queries_for_its_parts() {
    let shot = sheet_shot();
    let (server, session) = start_app_with_zenoh("test-sheet", sheet_source(&shot), sheet_locator(&shot)).await;
    let reply = json(&ask(&session, "sightline/test-sheet/locate?seq=3;kind=part;id=1", None).await.expect("OK"));
    let target = &reply["targets"][0];
    assert_eq!((target["kind"].as_str(), target["id"].as_u64()), (Some("part"), Some(1)), "{reply}");
    assert_eq!(target["state"], "aligned", "{reply}");
    let error = json(&ask(&session, "sightline/test-sheet/locate", Some("4 GRASP 3")).await.expect_err("ERR"));
    assert_eq!(error["code"], "NOT_ACTIONABLE", "part 3 is absent: {error}");
    session.close().await.expect("peer closes");
    server.shutdown().await.expect("clean shutdown");
}

//! Never a stale pose: a failing source and a stalled one refuse to answer, with the cause
//! (and the dashboard shows it in red), and a finished source's last frame is still answered.

use crate::common::*;
use sightline_scene::{FnSource, FrameSource, SourceError, SourcePoll, StillFrame};
use std::time::{Duration, Instant};

/// One frame, then nothing new ever (a camera that stopped).
struct OneThenSilent(Option<sightline_scene::Frame>);

impl FrameSource for OneThenSilent {
    fn describe(&self) -> String {
        "one frame, then silence".into()
    }
    fn period(&self) -> Duration {
        Duration::from_millis(10)
    }
    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        Ok(self.0.take().map_or(SourcePoll::Pending, |f| SourcePoll::Frame(Box::new(f))))
    }
}

/// Asks `request` until the reply starts with `want` (after its sequence number), for at most
/// 5 s; the last reply.
async fn ask_until(client: &mut Client, request: &str, want: &str) -> String {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        let reply = client.ask(request).await;
        if reply.split_once(' ').is_some_and(|(_, rest)| rest.starts_with(want)) || Instant::now() > end {
            return reply;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test]
async fn a_failing_source_refuses_every_pose_with_its_cause() {
    let source = FnSource::new("camera", Duration::from_millis(10), |i| {
        if i < 2 { Ok(tiny_frame(i, true)) } else { Err("camera unplugged".to_string()) }
    });
    let server = start(config(), Box::new(source), FakeLocator::new(Duration::ZERO)).await;
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let reply = ask_until(&mut client, "1 GRASP 3", "ERR SOURCE_FAILED").await;
    assert!(reply.starts_with("1 ERR SOURCE_FAILED") && reply.contains("camera unplugged"), "{reply}");
    for request in ["2 LOCATE labware 3", "3 PLACE 2", r#"{"seq":4,"cmd":"locate","kind":"labware","id":1}"#] {
        let reply = client.ask(request).await;
        assert!(reply.contains("SOURCE_FAILED") && !reply.contains(" OK "), "{request}: {reply}");
    }
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn a_stalled_source_refuses_poses_past_the_maximum_age() {
    let config = sightline_server::ServerConfig { max_frame_age: Some(Duration::from_millis(300)), ..config() };
    let source = OneThenSilent(Some(tiny_frame(6, true)));
    let server = start(config, Box::new(source), FakeLocator::new(Duration::ZERO)).await;
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let fresh = client.ask("1 GRASP 3").await;
    assert!(fresh.starts_with("1 OK GRASP labware 3"), "{fresh}");
    tokio::time::sleep(Duration::from_millis(350)).await;
    let stale = client.ask("2 GRASP 3").await;
    assert!(stale.starts_with("2 ERR STALE_FRAME") && stale.contains("frame 6") && stale.contains("300 ms"), "{stale}");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn a_finished_sources_last_frame_is_answered_at_any_age() {
    let config = sightline_server::ServerConfig { max_frame_age: Some(Duration::from_millis(50)), ..config() };
    let server = start(config, Box::new(StillFrame::new(tiny_frame(8, true))), FakeLocator::new(Duration::ZERO)).await;
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    tokio::time::sleep(Duration::from_millis(120)).await;
    let reply = client.ask("1 LOCATE labware 2").await;
    assert!(reply.starts_with("1 OK LOCATE labware 2"), "{reply}");
    server.shutdown().await.expect("clean shutdown");
}

#[cfg(target_os = "linux")]
#[tokio::test]
async fn no_pose_leaves_without_its_audit_record() {
    let config = sightline_server::ServerConfig { audit: Some("/dev/full".into()), ..config() };
    let server = start(config, Box::new(StillFrame::new(tiny_frame(2, true))), FakeLocator::new(Duration::ZERO)).await;
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let reply = client.ask("1 GRASP 3").await;
    assert!(reply.starts_with("1 ERR AUDIT") && reply.contains("withheld"), "{reply}");
    let reply = client.ask(r#"{"seq":2,"cmd":"locate","kind":"labware","id":1}"#).await;
    assert!(reply.contains(r#""code":"AUDIT""#) && !reply.contains("targets"), "{reply}");
    // Replies without a pose still go out.
    assert_eq!(client.ask("3 PING").await, "3 OK PONG");
    let status = client.ask("4 STATUS").await;
    let errors: u64 = status
        .split_once(" audit_errors=")
        .and_then(|(_, rest)| rest.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("STATUS counts audit errors: {status}"));
    assert!(errors >= 2, "{status}");
    server.shutdown().await.expect("clean shutdown");
}

/// The dashboard's health, polled until `ok` is `want` (at most 5 s).
async fn health_until(http: std::net::SocketAddr, want: bool) -> serde_json::Value {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        let state: serde_json::Value = serde_json::from_slice(&http_get(http, "/api/state").await.1).expect("JSON");
        if state["health"]["ok"] == want || Instant::now() > end {
            return state["health"].clone();
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test]
async fn the_dashboard_shows_why_no_pose_is_given() {
    let source = FnSource::new("camera", Duration::from_millis(10), |i| {
        if i < 2 { Ok(tiny_frame(i, true)) } else { Err("camera unplugged".to_string()) }
    });
    let server = start(config(), Box::new(source), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard");
    let health = health_until(http, false).await;
    assert_eq!(health["code"], "SOURCE_FAILED", "{health}");
    assert!(health["cause"].as_str().is_some_and(|c| c.contains("camera unplugged")), "{health}");
    let page = String::from_utf8(http_get(http, "/").await.1).expect("the page is text");
    assert!(page.contains(r#"<div id="health" role="alert">"#) && page.contains("#health.stale"), "a red banner");
    server.shutdown().await.expect("clean shutdown");

    let config = sightline_server::ServerConfig { max_frame_age: Some(Duration::from_millis(200)), ..config() };
    let server =
        start(config, Box::new(OneThenSilent(Some(tiny_frame(6, true)))), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard");
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let health = health_until(http, false).await;
    assert_eq!(health["code"], "STALE_FRAME", "{health}");
    assert!(health["cause"].as_str().is_some_and(|c| c.contains("frame 6") && c.contains("200 ms")), "{health}");
    server.shutdown().await.expect("clean shutdown");
}

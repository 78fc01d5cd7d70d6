//! Bounded under abuse (issue 23, items 4 and 6): idle line-protocol connections never lock a
//! working client out, half-open dashboard connections are capped and timed out, event streams
//! are capped, the picture is drawn once however many ask, wrong tokens back off, short tokens
//! are refused, and fuzzed AUTH lines never show the token.

use crate::common::*;
use sightline_contract::Report;
use sightline_scene::{Frame, StillFrame};
use sightline_server::protocol::Command;
use sightline_server::{AnnotateFn, Server, ServerConfig, ServerError, parse_request};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

#[tokio::test]
async fn idle_connections_never_lock_out_a_working_client() {
    // The default caps: 256 connections, 128 from one address.
    let server = start(config(), Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let addr = server.tcp_addr();
    let mut working = Client::connect(addr).await;
    assert_eq!(working.ask("1 PING").await, "1 OK PONG");
    let mut idle = Vec::new();
    for _ in 0..300 {
        idle.push(Client::connect(addr).await);
    }
    let mut fresh = Client::connect(addr).await;
    assert_eq!(fresh.ask("2 PING").await, "2 OK PONG", "a fresh client is answered");
    assert_eq!(working.ask("3 PING").await, "3 OK PONG", "a client that made a request keeps its slot");
    let notice = idle[0].line().await.expect("a notice");
    assert!(notice.starts_with("ERR BUSY a newer connection took the slot"), "{notice}");
    assert_eq!(idle[0].line().await, None, "then closed");
    let status = fresh.ask("4 STATUS").await;
    assert!(status.contains(" clients=128 "), "one address holds 128 slots at most: {status}");
    #[cfg(target_os = "linux")]
    {
        // The robot on another address is not counted with them.
        let socket = tokio::net::TcpSocket::new_v4().expect("socket");
        socket.bind("127.0.0.2:0".parse().expect("address")).expect("bind 127.0.0.2");
        let stream = socket.connect(addr).await.expect("connect from 127.0.0.2");
        let (read, write) = stream.into_split();
        let mut robot = Client { read: tokio::io::BufReader::new(read), write };
        assert_eq!(robot.ask("5 PING").await, "5 OK PONG");
    }
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn half_open_dashboard_connections_are_capped_and_timed_out() {
    let config = ServerConfig { max_http_connections: 8, http_header_timeout: Duration::from_millis(300), ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard");
    let mut half_open = Vec::new();
    for _ in 0..200 {
        let mut stream = TcpStream::connect(http).await.expect("connect");
        // Beyond the cap the server may have closed it already.
        let _ = stream.write_all(b"GET /api/state HTTP/1.1\r\nHost: ").await;
        half_open.push(stream);
    }
    let mut robot = Client::connect(server.tcp_addr()).await;
    assert_eq!(robot.ask("1 PING").await, "1 OK PONG");
    // Each is closed: beyond the cap at once, within it after the header timeout.
    for (i, stream) in half_open.iter_mut().enumerate() {
        let mut rest = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(5), stream.read_to_end(&mut rest)).await;
        assert!(read.is_ok(), "half-open connection {i} still open after 5 s");
    }
    let (head, _) = http_get(http, "/api/state").await;
    assert!(head.starts_with("HTTP/1.1 200"), "the dashboard answers again: {head}");
    server.shutdown().await.expect("clean shutdown");
}

/// Opens `/events` and reads its response's status line; the stream stays open.
async fn open_events(http: std::net::SocketAddr) -> (TcpStream, String) {
    let mut stream = TcpStream::connect(http).await.expect("connect");
    let request = format!("GET /events HTTP/1.1\r\nHost: {http}\r\n\r\n");
    stream.write_all(request.as_bytes()).await.expect("send");
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n") {
        let read = tokio::time::timeout(Duration::from_secs(5), stream.read(&mut byte)).await;
        assert!(matches!(read, Ok(Ok(1))), "a status line");
        head.push(byte[0]);
    }
    (stream, String::from_utf8_lossy(&head).into_owned())
}

#[tokio::test]
async fn event_streams_are_capped() {
    let config = ServerConfig { max_event_streams: 2, ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let http = server.http_addr().expect("dashboard");
    let (first, head) = open_events(http).await;
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    let (_second, head) = open_events(http).await;
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    let (_, head) = open_events(http).await;
    assert!(head.starts_with("HTTP/1.1 503"), "a third stream: {head}");
    drop(first);
    // Its slot comes back once the server notices the stream is gone (its next event).
    let mut client = Client::connect(server.tcp_addr()).await;
    let mut reopened = String::new();
    for seq in 0..100 {
        client.ask(&format!("{seq} PING")).await;
        reopened = open_events(http).await.1;
        if reopened.starts_with("HTTP/1.1 200") {
            break;
        }
    }
    assert!(reopened.starts_with("HTTP/1.1 200"), "a closed stream frees its slot: {reopened}");
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn parallel_picture_requests_share_one_drawing() {
    let draws = Arc::new(AtomicUsize::new(0));
    let counter = draws.clone();
    let annotate: AnnotateFn = Arc::new(move |frame: &Frame, _: &Report| {
        counter.fetch_add(1, Ordering::SeqCst);
        // Long enough for every request to arrive while it draws.
        std::thread::sleep(Duration::from_millis(100));
        frame.color.clone()
    });
    let source = Box::new(StillFrame::new(tiny_frame(3, true)));
    let server = Server::start(config(), source, FakeLocator::new(Duration::ZERO), Some(annotate))
        .await
        .expect("server starts on loopback");
    let http = server.http_addr().expect("dashboard");
    for _ in 0..200 {
        let state: serde_json::Value = serde_json::from_slice(&http_get(http, "/api/state").await.1).expect("JSON");
        if !state["report"].is_null() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let requests: Vec<_> = (0..16).map(|_| tokio::spawn(async move { http_get(http, "/frame.jpg").await })).collect();
    for request in requests {
        let (head, body) = request.await.expect("request task");
        assert!(head.starts_with("HTTP/1.1 200") && body.starts_with(&[0xff, 0xd8]), "{head}");
    }
    assert_eq!(draws.load(Ordering::SeqCst), 1, "16 parallel requests, one drawing");
    server.shutdown().await.expect("clean shutdown");
}

const TOKEN: &str = "Qx7-fz9Lm2pR4vW8";

/// True when `text` shows the token in any letter case.
fn shows_token(text: &str) -> bool {
    text.to_ascii_lowercase().contains(&TOKEN.to_ascii_lowercase())
}

/// Asks `line` on a connection of its own.
async fn ask_once(addr: std::net::SocketAddr, line: &str) -> String {
    Client::connect(addr).await.ask(line).await
}

#[tokio::test]
async fn wrong_tokens_back_off_per_address() {
    let config = ServerConfig { token: Some(TOKEN.into()), ..config() };
    let server = start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO)).await;
    let addr = server.tcp_addr();
    for _ in 0..3 {
        assert_eq!(ask_once(addr, "1 AUTH wrong-guess-00000").await, "1 ERR AUTH_FAILED wrong token, closing");
    }
    assert_eq!(
        ask_once(addr, "2 AUTH wrong-guess-00000").await,
        "2 ERR AUTH_FAILED wrong token: retry in 250 ms, closing"
    );
    // During the wait even the right token is not checked.
    let held = ask_once(addr, &format!("3 AUTH {TOKEN}")).await;
    let wait_ms: u64 = held
        .strip_prefix("3 ERR AUTH_FAILED too many wrong tokens from 127.0.0.1: retry in ")
        .and_then(|rest| rest.strip_suffix(" ms, closing"))
        .and_then(|ms| ms.parse().ok())
        .unwrap_or_else(|| panic!("a wait: {held}"));
    assert!((1..=250).contains(&wait_ms), "{held}");
    tokio::time::sleep(Duration::from_millis(wait_ms + 20)).await;
    assert_eq!(ask_once(addr, &format!("4 AUTH {TOKEN}")).await, "4 OK AUTH");
    assert_eq!(
        ask_once(addr, "5 AUTH wrong-guess-00000").await,
        "5 ERR AUTH_FAILED wrong token, closing",
        "count cleared"
    );
    server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn short_tokens_are_refused_at_start() {
    let config = ServerConfig { token: Some("fifteen-chars15".into()), ..config() };
    let refused = Server::start(config, Box::new(NoFrames), FakeLocator::new(Duration::ZERO), None).await;
    let Err(ServerError::Config(message)) = refused else { panic!("a short token is refused: {refused:?}") };
    assert!(message.contains("15 characters, at least 16"), "{message}");
    assert!(!message.contains("fifteen"), "the message does not quote the token: {message}");
}

/// A small seeded generator (SplitMix64), so the fuzzed lines are the same on every run.
struct Lines(u64);

impl Lines {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// True once in `n` draws.
    fn one_in(&mut self, n: u64) -> bool {
        self.next().is_multiple_of(n)
    }

    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items[(self.next() % items.len() as u64) as usize]
    }

    /// The token in one of its shapes: whole, glued to other text, cut, doubled, quoted.
    fn token_shape(&mut self) -> String {
        let cut = 1 + (self.next() % (TOKEN.len() as u64 - 1)) as usize;
        match self.next() % 7 {
            0 => TOKEN.to_string(),
            1 => format!("{TOKEN}x"),
            2 => format!("x{TOKEN}"),
            3 => format!("{TOKEN}{TOKEN}"),
            4 => format!("{}\u{1}{}", &TOKEN[..cut], &TOKEN[cut..]),
            5 => format!("\"{TOKEN}\""),
            _ => format!("{TOKEN}\u{7f}"),
        }
    }

    /// One request line (without its `\n`, and never holding one).
    fn line(&mut self) -> Vec<u8> {
        let token = self.token_shape();
        if self.one_in(3) {
            let json = [
                format!(r#"{{"seq":1,"cmd":"auth","token":"{TOKEN}"}}"#),
                format!(r#"{{"cmd":"auth","token":"{TOKEN}","x":1}}"#),
                format!(r#"{{"cmd":"AUTH","token":{token}}}"#),
                format!(r#"{{"seq":"{TOKEN}","cmd":"ping"}}"#),
                format!(r#"{{"cmd":"{TOKEN}"}}"#),
                format!(r#"{{"seq":2,"cmd":"locate","kind":"{TOKEN}","id":1}}"#),
                format!(r#"{{"seq":3,"cmd":"format","format":"{TOKEN}"}}"#),
                format!(r#"{{"cmd":"auth","token":"{TOKEN}""#),
            ];
            return json[(self.next() % json.len() as u64) as usize].clone().into_bytes();
        }
        let words = ["AUTH", "auth", "Auth", "AUTH:", "PING", "LOCATE", "GRASP", "FORMAT", "1", "7", "99999999999"];
        let separators = [" ", "  ", "\t", "\u{1}", " \r"];
        let mut line = String::new();
        if self.one_in(2) {
            line.push_str(&format!("{} ", self.next() % 100));
        }
        let parts = 1 + self.next() % 4;
        for i in 0..parts {
            if i > 0 {
                line.push_str(self.pick(&separators));
            }
            if self.one_in(2) { line.push_str(&token) } else { line.push_str(self.pick(&words)) }
        }
        let mut bytes = line.into_bytes();
        if self.one_in(5) {
            bytes.push(0x80 + (self.next() % 0x7f) as u8);
        }
        bytes
    }
}

#[tokio::test]
async fn fuzzed_auth_lines_never_show_the_token() {
    let dir = tempfile::tempdir().expect("temp dir");
    let audit = dir.path().join("audit.jsonl");
    let config = ServerConfig { token: Some(TOKEN.into()), audit: Some(audit.clone()), ..config() };
    // A frame, so that located kinds reach the application (whose errors quote them).
    let server = start(config, Box::new(StillFrame::new(tiny_frame(1, true))), FakeLocator::new(Duration::ZERO)).await;
    let addr = server.tcp_addr();
    // One client authenticated before any wrong token (no backoff yet), one that never is.
    let mut authed = Client::connect(addr).await;
    assert_eq!(authed.ask(&format!("AUTH {TOKEN}")).await, "OK AUTH");
    let mut anonymous = Client::connect(addr).await;
    let mut lines = Lines(23);
    for case in 0..200 {
        let line = lines.line();
        let shown = String::from_utf8_lossy(&line).into_owned();
        let mut framed = line.clone();
        framed.push(b'\n');
        anonymous.send_raw(&framed).await;
        match anonymous.line().await {
            Some(reply) => {
                assert!(!shows_token(&reply), "case {case} {shown:?}: {reply}");
                if reply.contains("AUTH_FAILED") {
                    assert_eq!(anonymous.line().await, None, "a wrong token closes");
                    anonymous = Client::connect(addr).await;
                }
            }
            None => anonymous = Client::connect(addr).await,
        }
        // An AUTH (refused while the address backs off) would close the authenticated client: it
        // gets every other line.
        let auth = matches!(parse_request(&line), Ok(r) if matches!(r.command, Command::Auth(_)));
        if !auth {
            authed.send_raw(&framed).await;
            let reply = authed.line().await.unwrap_or_else(|| panic!("case {case} {shown:?} closed the client"));
            assert!(!shows_token(&reply), "case {case} {shown:?}, authenticated: {reply}");
        }
    }
    let (_, state) = http_get(server.http_addr().expect("dashboard"), "/api/state").await;
    assert!(!shows_token(&String::from_utf8_lossy(&state)), "the dashboard state shows the token");
    server.shutdown().await.expect("clean shutdown");
    let log = std::fs::read_to_string(&audit).expect("audit file");
    assert!(log.lines().count() > 200, "every exchange is logged");
    assert!(!shows_token(&log), "the audit log shows the token");
}

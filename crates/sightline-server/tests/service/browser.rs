//! The dashboard in a real headless Chromium, driven over WebDriver (chromedriver) by a small
//! HTTP client on 127.0.0.1: the page opens, a robot client sends a TCP request, and the reply
//! and the picture appear in the page.
//!
//! Needs Debian's `chromium` and `chromium-driver` (`SIGHTLINE_CHROMIUM`,
//! `SIGHTLINE_CHROMEDRIVER` override the paths). Run with
//! `cargo test -p sightline-server --test service browser -- --ignored`.

use crate::common::*;
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// Kills chromedriver (and so its browser) when the test ends, pass or fail.
struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

async fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&Value>) -> Result<Value, String> {
    let mut stream = tokio::net::TcpStream::connect(addr).await.map_err(|e| format!("connect {addr}: {e}"))?;
    let body = body.map(Value::to_string).unwrap_or_default();
    let request = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\
         Connection: close\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).await.map_err(|e| e.to_string())?;
    // chromedriver keeps the connection open: read the headers, then Content-Length bytes.
    let read = async {
        let mut bytes = Vec::new();
        let mut chunk = [0u8; 4096];
        loop {
            if let Some(end) = bytes.windows(4).position(|w| w == b"\r\n\r\n") {
                let head = String::from_utf8_lossy(&bytes[..end]).to_ascii_lowercase();
                let length = head
                    .lines()
                    .find_map(|l| l.strip_prefix("content-length:").and_then(|v| v.trim().parse::<usize>().ok()));
                if length.is_some_and(|n| bytes.len() >= end + 4 + n) {
                    return Ok::<_, std::io::Error>(bytes);
                }
            }
            let n = stream.read(&mut chunk).await?;
            if n == 0 {
                return Ok(bytes);
            }
            bytes.extend_from_slice(&chunk[..n]);
        }
    };
    let bytes = tokio::time::timeout(Duration::from_secs(30), read)
        .await
        .map_err(|_| format!("{method} {path}: no answer"))?
        .map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&bytes);
    let (head, body) = text.split_once("\r\n\r\n").ok_or("no header end")?;
    let body =
        if head.to_ascii_lowercase().contains("transfer-encoding: chunked") { dechunk(body) } else { body.to_string() };
    serde_json::from_str(&body).map_err(|e| format!("{method} {path}: {e}: {head} {body}"))
}

fn dechunk(body: &str) -> String {
    let mut out = String::new();
    let mut rest = body;
    while let Some((size, after)) = rest.split_once("\r\n") {
        let Ok(size) = usize::from_str_radix(size.trim(), 16) else { break };
        if size == 0 || after.len() < size {
            break;
        }
        out.push_str(&after[..size]);
        rest = after[size..].trim_start_matches("\r\n");
    }
    out
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

async fn poll<T>(what: &str, timeout: Duration, mut probe: impl AsyncFnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(value) = probe().await {
            return value;
        }
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs chromium"]
async fn the_dashboard_shows_replies_and_the_picture_live() {
    let chromium = std::env::var("SIGHTLINE_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let chromedriver = std::env::var("SIGHTLINE_CHROMEDRIVER").unwrap_or_else(|_| "/usr/bin/chromedriver".into());
    let server = start(config(), stream_source(Duration::from_millis(100)), FakeLocator::new(Duration::ZERO)).await;
    let page = format!("http://{}/", server.http_addr().expect("dashboard"));

    let port = free_port();
    let driver_addr: SocketAddr = ([127, 0, 0, 1], port).into();
    let _driver = Driver(
        Command::new(&chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("{chromedriver}: {e}")),
    );
    poll("chromedriver", Duration::from_secs(20), async || {
        http(driver_addr, "GET", "/status", None).await.ok().filter(|v| v["value"]["ready"] == true)
    })
    .await;
    let profile = tempfile::tempdir().expect("profile dir");
    let capabilities = json!({ "capabilities": { "alwaysMatch": {
        "browserName": "chrome",
        "goog:chromeOptions": { "binary": chromium, "args": [
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-dev-shm-usage", format!("--user-data-dir={}", profile.path().display()),
        ]}
    }}});
    let session = http(driver_addr, "POST", "/session", Some(&capabilities)).await.expect("a session");
    let id = session["value"]["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {session}")).to_string();
    let script = |source: &str| json!({ "script": source, "args": [] });
    let run = async |source: &str| -> Value {
        http(driver_addr, "POST", &format!("/session/{id}/execute/sync"), Some(&script(source)))
            .await
            .map(|v| v["value"].clone())
            .unwrap_or(Value::Null)
    };
    http(driver_addr, "POST", &format!("/session/{id}/url"), Some(&json!({ "url": page }))).await.expect("navigate");
    poll("the event stream", Duration::from_secs(20), async || {
        (run("return document.body.dataset.live || ''").await == "1").then_some(())
    })
    .await;
    assert_eq!(run("return document.getElementById('tcp').textContent").await, server.tcp_addr().to_string());

    let mut robot = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut robot).await;
    let reply = robot.ask("77 LOCATE labware 3").await;
    assert!(reply.starts_with("77 OK LOCATE labware 3 found"), "{reply}");

    let seen = poll("the reply and the picture", Duration::from_secs(20), async || {
        let state = run("const img = document.getElementById('picture');
             return { log: document.getElementById('log').innerText, serial: img.dataset.serial,
                      width: img.naturalWidth, marks: document.getElementById('overlay').childElementCount,
                      clients: document.getElementById('client-count').textContent,
                      timings: document.getElementById('timings').innerText };")
        .await;
        let ready = state["log"].as_str().is_some_and(|log| log.contains(&reply))
            && state["serial"].as_str().is_some_and(|s| !s.is_empty())
            && state["width"] == WIDTH;
        ready.then_some(state)
    })
    .await;
    assert!(seen["marks"].as_u64().is_some_and(|n| n >= 3), "polygon, cross and label drawn: {seen}");
    assert_eq!(seen["clients"], "1", "{seen}");
    assert!(seen["timings"].as_str().is_some_and(|t| t.contains("detect")), "{seen}");
    let _ = http(driver_addr, "DELETE", &format!("/session/{id}"), None).await;
    server.shutdown().await.expect("clean shutdown");
}

//! `sightline serve --app sheet` as a user runs it: a simulated sheet written to a folder,
//! replayed to the sheet application, asked over TCP on loopback.

use std::io::{BufRead, BufReader, Lines, Write};
use std::net::TcpStream;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// Kills the server when the test ends, however it ends.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `sightline serve ARGS` on free loopback ports: the server, its first line (which ends
/// with the TCP address) and the rest of its standard output, which must stay open while it runs
/// (it prints more lines, and a closed pipe would end it).
fn serve(args: &[&str]) -> (Running, String, Lines<BufReader<ChildStdout>>) {
    let mut server = Running(
        Command::new(env!("CARGO_BIN_EXE_sightline"))
            .arg("serve")
            .args(args)
            .args(["--port", "0", "--http-port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    let mut lines = BufReader::new(server.0.stdout.take().unwrap()).lines();
    let first = lines.next().expect("a first line").unwrap();
    (server, first, lines)
}

#[test]
fn the_sheet_application_is_served_from_a_replayed_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("sheet");
    let scene = scene.to_str().unwrap();
    // Two parts, the first aligned, the second absent.
    let written = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .args(["sim", "sheet", "--seed", "4", "--frames", "3", "--out", scene])
        .args(["--set", "grid_cols=2", "--set", "grid_rows=1", "--set", "states=aligned,absent"])
        .args(["--set", "sheet_width_m=0.44", "--set", "sheet_height_m=0.22"])
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", String::from_utf8_lossy(&written.stderr));
    let (_server, first, _stdout) = serve(&["--app", "sheet", "--scene", scene, "--period-s", "0.05"]);
    let addr = first.rsplit(' ').next().unwrap().to_string();
    assert!(first.contains("sheet") && addr.starts_with("127.0.0.1:"), "{first}");
    let stream = TcpStream::connect(&addr).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut ask = |request: &str| {
        (&stream).write_all(format!("{request}\n").as_bytes()).unwrap();
        let mut reply = String::new();
        reader.read_line(&mut reply).unwrap();
        reply
    };
    // The first frames may still be on their way: NO_FRAME until one came.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut reply = ask("1 LOCATE part 1");
    while reply.contains("NO_FRAME") && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
        reply = ask("1 LOCATE part 1");
    }
    assert!(reply.starts_with("1 OK LOCATE part 1 aligned"), "{reply}");
    let reply = ask("2 GRASP 2");
    assert!(reply.starts_with("2 ERR NOT_ACTIONABLE part 2"), "{reply}");
    let reply = ask("3 PLACE 1");
    assert!(reply.starts_with("3 ERR UNKNOWN_TARGET"), "{reply}");
}

#[cfg(unix)]
#[test]
fn sigterm_ends_the_service_with_its_stop_record() {
    let dir = tempfile::tempdir().unwrap();
    let audit = dir.path().join("audit.jsonl");
    let watched = dir.path().join("none");
    let (mut server, first, _stdout) =
        serve(&["--watch", watched.to_str().unwrap(), "--audit", audit.to_str().unwrap()]);
    let addr = first.rsplit(' ').next().unwrap().to_string();
    let mut client = TcpStream::connect(&addr).unwrap();
    client.write_all(b"1 PING\n").unwrap();
    let mut reply = String::new();
    BufReader::new(client.try_clone().unwrap()).read_line(&mut reply).unwrap();
    assert_eq!(reply, "1 OK PONG\n");
    let status = Command::new("kill").args(["-TERM", &server.0.id().to_string()]).status().unwrap();
    assert!(status.success());
    let deadline = Instant::now() + Duration::from_secs(20);
    let exit = loop {
        if let Some(exit) = server.0.try_wait().unwrap() {
            break exit;
        }
        assert!(Instant::now() < deadline, "still running 20 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(exit.success(), "{exit:?}");
    let log = std::fs::read_to_string(&audit).unwrap();
    let last = log.lines().last().unwrap_or_default();
    assert!(last.contains(r#""stop""#), "the last record is the stop: {log}");
    assert!(log.contains(r#""disconnect""#), "the client's disconnect is recorded: {log}");
}

/// A service whose standard output is closed before it writes a byte (a service manager that
/// does not read it) serves all the same: the closed pipe loses its banner, not the service.
#[test]
fn the_service_outlives_its_standard_output() {
    let dir = tempfile::tempdir().unwrap();
    let watched = dir.path().join("none");
    let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).unwrap().port();
    let mut server = Running(
        Command::new(env!("CARGO_BIN_EXE_sightline"))
            .args(["serve", "--watch", watched.to_str().unwrap(), "--http-port", "0"])
            .args(["--port", &port.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    drop(server.0.stdout.take());
    let deadline = Instant::now() + Duration::from_secs(30);
    let client = loop {
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(client) => break client,
            Err(e) => {
                assert!(server.0.try_wait().unwrap().is_none(), "the service ended: {e}");
                assert!(Instant::now() < deadline, "no service on port {port} within 30 s: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    };
    client.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    (&client).write_all(b"1 PING\n").unwrap();
    let mut reply = String::new();
    BufReader::new(&client).read_line(&mut reply).unwrap();
    assert_eq!(reply, "1 OK PONG\n");
    assert!(server.0.try_wait().unwrap().is_none(), "still serving");
}

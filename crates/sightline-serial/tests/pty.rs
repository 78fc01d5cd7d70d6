//! The robot link against a fake robot on a pseudo-terminal pair (no hardware): the link opens
//! the slave side by path with `RobotLink::open` (8N1), the robot thread talks on the master.
#![cfg(unix)]

use serialport::{SerialPort, TTYPort};
use sightline_geometry::{RigidTransform, Vector3};
use sightline_serial::{LinkConfig, LinkError, Pick, RobotLink, decode_frame};
use std::io::{BufRead, BufReader, Write};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

/// How the fake robot answers the n-th frame it receives.
#[derive(Clone, Copy)]
enum Answer {
    Ack,
    Nak,
    Silence,
    Garbage,
}

/// Spawns a robot on `master` answering frames per `script` (then ACK); sends every decoded
/// frame line to the returned channel.
fn robot(master: TTYPort, script: Vec<Answer>) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let mut writer = master.try_clone_native().expect("clone master");
        let mut reader = BufReader::new(master);
        let mut n = 0;
        loop {
            let mut line = String::new();
            match reader.read_line(&mut line) {
                Ok(0) => return,
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(_) => return,
            }
            let Ok(frame) = decode_frame(&line) else { continue };
            let _ = tx.send(line.clone());
            let answer = script.get(n).copied().unwrap_or(Answer::Ack);
            n += 1;
            let reply = match answer {
                Answer::Ack => format!("ACK {}\r\n", frame.seq),
                Answer::Nak => format!("NAK {} checksum mismatch\r\n", frame.seq),
                Answer::Silence => continue,
                Answer::Garbage => "\u{1b}[2J@@ READY? ##\r\nACK\r\nACK 9999x\r\n".to_string(),
            };
            if writer.write_all(reply.as_bytes()).and_then(|_| writer.flush()).is_err() {
                return;
            }
        }
    });
    rx
}

fn link(script: Vec<Answer>, config: LinkConfig) -> (RobotLink<Box<dyn SerialPort>>, mpsc::Receiver<String>, TTYPort) {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    master.set_timeout(Duration::from_millis(20)).expect("timeout");
    let path = slave.name().expect("slave name");
    let link = RobotLink::open(&path, 115_200, config).expect("open slave");
    let rx = robot(master, script);
    (link, rx, slave)
}

fn pick(id: u32) -> Pick {
    let target = RigidTransform::from_translation(Vector3::new(0.1 * id as f64, 0.2, 0.003));
    Pick {
        part_id: id,
        target,
        approach: Some(RigidTransform::from_translation(Vector3::new(0.1 * id as f64, 0.2, 0.103))),
    }
}

fn fast() -> LinkConfig {
    LinkConfig { ack_timeout: Duration::from_millis(150), retries: 2, max_line: 256 }
}

#[test]
fn picks_are_framed_acknowledged_and_numbered() {
    let (mut link, rx, _slave) = link(vec![], fast());
    for id in 1..=3 {
        let seq = link.send(&pick(id)).expect("acknowledged");
        assert_eq!(seq as u32, id - 1);
        let line = rx.recv_timeout(Duration::from_secs(2)).expect("robot got the frame");
        let frame = decode_frame(&line).expect("valid frame");
        assert_eq!(frame.part_id, id);
        assert_eq!(frame.seq, seq);
        assert!((frame.target[0] - 100.0 * id as f64).abs() < 1e-9);
        assert_eq!(frame.approach.map(|a| a[2]), Some(103.0));
        assert!(line.ends_with("\r\n"));
    }
    assert_eq!(link.stats().resends, 0);
}

#[test]
fn nak_and_silence_are_retried_with_the_same_sequence_number() {
    let (mut link, rx, _slave) = link(vec![Answer::Nak, Answer::Silence], fast());
    let seq = link.send(&pick(5)).expect("third attempt acknowledged");
    let seqs: Vec<u16> =
        (0..3).map(|_| decode_frame(&rx.recv_timeout(Duration::from_secs(2)).unwrap()).unwrap().seq).collect();
    assert_eq!(seqs, vec![seq; 3]);
    let stats = link.stats();
    assert_eq!((stats.frames_sent, stats.resends, stats.naks, stats.timeouts), (3, 2, 1, 1));
}

#[test]
fn a_silent_robot_times_out_with_a_clear_error() {
    let (mut link, _rx, _slave) = link(vec![Answer::Silence; 10], fast());
    let start = std::time::Instant::now();
    let err = link.send(&pick(2)).unwrap_err();
    let elapsed = start.elapsed();
    assert!(matches!(err, LinkError::NoAck { seq: 0, attempts: 3, .. }), "{err}");
    assert!(err.to_string().contains("timeout"), "{err}");
    assert!(elapsed >= Duration::from_millis(440) && elapsed < Duration::from_secs(3), "{elapsed:?}");
}

#[test]
fn a_robot_answering_garbage_is_not_taken_for_an_ack() {
    let (mut link, _rx, _slave) = link(vec![Answer::Garbage; 10], fast());
    let err = link.send(&pick(4)).unwrap_err();
    assert!(err.to_string().contains("garbage"), "{err}");
    assert!(link.stats().garbage_lines >= 3);
}

#[test]
fn garbage_then_ack_recovers() {
    let (mut link, _rx, _slave) = link(vec![Answer::Garbage], fast());
    assert_eq!(link.send(&pick(8)).expect("second attempt acknowledged"), 0);
    assert_eq!(link.send(&pick(9)).expect("next pick"), 1);
}

#[test]
fn a_missing_port_is_named() {
    let err = RobotLink::open("/dev/does-not-exist-sightline", 9600, fast()).unwrap_err();
    assert!(err.to_string().contains("/dev/does-not-exist-sightline"), "{err}");
}

//! The robot link over a serial port (seed 003 §3.1: "the data is shared with the robot via serial
//! communication … uploads to the robot the calculated position and pose of the robot target").
//!
//! # Line format (ABB-friendly)
//! One pick per line, ASCII, NMEA-style framing, parsed in RAPID with `StrPart` / `StrToVal`:
//!
//! ```text
//! $SEQ,ID,X,Y,Z,QW,QX,QY,QZ[,AX,AY,AZ,AQW,AQX,AQY,AQZ]*CS\r\n
//! ```
//! * `SEQ` — sequence number, decimal, 0‥65535, incremented per new pick (wrapping); a resend
//!   after a timeout or NAK keeps its number so the robot can drop duplicates.
//! * `ID` — the part id from the layout.
//! * `X,Y,Z` — the target position in the robot base frame, millimetres, 2 decimals.
//! * `QW,QX,QY,QZ` — the target orientation as a unit quaternion in ABB's order (`q1 = w`), 6
//!   decimals; together with `X,Y,Z` this is RAPID's `robtarget.trans` and `robtarget.rot`
//!   ([`sightline_geometry::PoseFormat::Abb`]).
//! * optional `AX…AQZ` — an approach pose (tilted parts: a point out along the part normal).
//! * `CS` — checksum: XOR of every byte strictly between `$` and `*`, two uppercase hex digits.
//!
//! Example: `$7,12,350.00,-120.50,4.20,1.000000,0.000000,0.000000,0.000000*5C\r\n` (checksum
//! as computed by [`checksum`]).
//!
//! # Acknowledgement
//! The robot answers each line with `ACK SEQ` or `NAK SEQ reason` (terminated by `\n` or `\r\n`).
//! [`RobotLink::send`] waits up to [`LinkConfig::ack_timeout`] for the ACK of its sequence
//! number; lines that are neither (garbage, an old ACK) are counted and skipped. On a NAK, a
//! timeout or garbage-only traffic it resends, up to [`LinkConfig::retries`] more times, then
//! returns a [`LinkError`] naming the sequence number, the attempts and the last thing heard.
//!
//! # Transport
//! [`RobotLink`] works over any `Read + Write`; reads must time out (return
//! `ErrorKind::TimedOut` or `WouldBlock`) rather than block forever so that the deadline can be
//! enforced. [`RobotLink::open`] opens a serial port 8N1, no flow control, at a given baud rate,
//! with a short read timeout.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

use sightline_geometry::{PoseFormat, RigidTransform};
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Errors of the robot link.
#[derive(Debug, Error)]
pub enum LinkError {
    /// The serial port could not be opened or configured.
    #[error("serial port {port}: {message}")]
    Open {
        /// Port path.
        port: String,
        /// What the OS said.
        message: String,
    },
    /// Reading or writing failed.
    #[error("serial I/O while sending #{seq}: {source}")]
    Io {
        /// Sequence number being sent.
        seq: u16,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The other end closed the link.
    #[error("link closed by the robot while waiting for ACK {seq}")]
    Disconnected {
        /// Sequence number being sent.
        seq: u16,
    },
    /// No acknowledgement after every attempt.
    #[error("no ACK for #{seq} after {attempts} attempts ({timeout_ms} ms each): {last}")]
    NoAck {
        /// Sequence number.
        seq: u16,
        /// Attempts made.
        attempts: u32,
        /// Timeout per attempt, milliseconds.
        timeout_ms: u64,
        /// Last thing heard (`timeout`, `NAK reason`, `garbage "…"`).
        last: String,
    },
    /// A pose that cannot be framed (non-finite values).
    #[error("pick for part {part_id}: {reason}")]
    BadPick {
        /// Part id.
        part_id: u32,
        /// What is wrong.
        reason: String,
    },
    /// A line that does not parse as a pick frame.
    #[error("bad frame {line:?}: {reason}")]
    BadFrame {
        /// The line.
        line: String,
        /// What is wrong.
        reason: String,
    },
}

/// One pick for the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    /// Part id.
    pub part_id: u32,
    /// `base_from_tool` target.
    pub target: RigidTransform,
    /// Optional approach pose.
    pub approach: Option<RigidTransform>,
}

/// XOR of the bytes, as NMEA 0183.
pub fn checksum(body: &[u8]) -> u8 {
    body.iter().fold(0, |acc, b| acc ^ b)
}

fn push_pose(body: &mut String, pose: &RigidTransform) {
    let v = PoseFormat::Abb.encode(pose).values;
    body.push_str(&format!(",{:.2},{:.2},{:.2},{:.6},{:.6},{:.6},{:.6}", v[0], v[1], v[2], v[3], v[4], v[5], v[6]));
}

/// Frames a pick as one line (with `\r\n`).
pub fn encode_frame(seq: u16, pick: &Pick) -> Result<String, LinkError> {
    let poses = std::iter::once(&pick.target).chain(pick.approach.as_ref());
    for pose in poses {
        let v = PoseFormat::Abb.encode(pose).values;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(LinkError::BadPick { part_id: pick.part_id, reason: "pose has a non-finite value".into() });
        }
    }
    let mut body = format!("{seq},{}", pick.part_id);
    push_pose(&mut body, &pick.target);
    if let Some(approach) = &pick.approach {
        push_pose(&mut body, approach);
    }
    Ok(format!("${body}*{:02X}\r\n", checksum(body.as_bytes())))
}

/// A frame as the robot parses it.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedFrame {
    /// Sequence number.
    pub seq: u16,
    /// Part id.
    pub part_id: u32,
    /// Target: x, y, z (mm), qw, qx, qy, qz.
    pub target: [f64; 7],
    /// Approach, if sent.
    pub approach: Option<[f64; 7]>,
}

/// Parses a frame line (the robot side; used by tests and simulators). Checks the checksum.
pub fn decode_frame(line: &str) -> Result<DecodedFrame, LinkError> {
    let bad = |reason: &str| LinkError::BadFrame { line: line.to_string(), reason: reason.to_string() };
    let line_trim = line.trim_end_matches(['\r', '\n']);
    let inner = line_trim.strip_prefix('$').ok_or_else(|| bad("does not start with $"))?;
    let (body, cs) = inner.rsplit_once('*').ok_or_else(|| bad("no * before the checksum"))?;
    let expected = u8::from_str_radix(cs, 16).map_err(|_| bad("checksum is not two hex digits"))?;
    if cs.len() != 2 || checksum(body.as_bytes()) != expected {
        return Err(bad(&format!("checksum {cs} does not match {:02X}", checksum(body.as_bytes()))));
    }
    let fields: Vec<&str> = body.split(',').collect();
    if fields.len() != 9 && fields.len() != 16 {
        return Err(bad(&format!("{} fields; expected 9 or 16", fields.len())));
    }
    let seq = fields[0].parse::<u16>().map_err(|_| bad("sequence number"))?;
    let part_id = fields[1].parse::<u32>().map_err(|_| bad("part id"))?;
    let mut values = [0.0; 14];
    for (slot, text) in values.iter_mut().zip(&fields[2..]) {
        *slot = text.parse::<f64>().map_err(|_| bad(&format!("value {text:?}")))?;
    }
    let mut target = [0.0; 7];
    target.copy_from_slice(&values[..7]);
    let approach = (fields.len() == 16).then(|| {
        let mut a = [0.0; 7];
        a.copy_from_slice(&values[7..14]);
        a
    });
    Ok(DecodedFrame { seq, part_id, target, approach })
}

/// What the robot answered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// `ACK SEQ`.
    Ack(u16),
    /// `NAK SEQ reason`.
    Nak(u16, String),
}

/// Parses `ACK SEQ` / `NAK SEQ reason`; `None` for anything else.
pub fn parse_reply(line: &str) -> Option<Reply> {
    let line = line.trim();
    let mut parts = line.splitn(3, ' ');
    let word = parts.next()?;
    let seq = parts.next()?.trim().parse::<u16>().ok()?;
    match word {
        "ACK" => parts.next().is_none().then_some(Reply::Ack(seq)),
        "NAK" => Some(Reply::Nak(seq, parts.next().unwrap_or("").trim().to_string())),
        _ => None,
    }
}

/// Timeout and retry policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// How long to wait for the ACK of one attempt.
    pub ack_timeout: Duration,
    /// Resends after the first attempt.
    pub retries: u32,
    /// Longest reply line accepted; longer input is garbage.
    pub max_line: usize,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self { ack_timeout: Duration::from_millis(500), retries: 2, max_line: 256 }
    }
}

/// Counters of a link, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Frames written (including resends).
    pub frames_sent: u64,
    /// Resends.
    pub resends: u64,
    /// NAKs received.
    pub naks: u64,
    /// Attempts that timed out.
    pub timeouts: u64,
    /// Reply lines that were neither an ACK nor a NAK for the pending frame.
    pub garbage_lines: u64,
}

/// The robot link over any byte stream.
#[derive(Debug)]
pub struct RobotLink<T> {
    io: T,
    config: LinkConfig,
    next_seq: u16,
    buffer: Vec<u8>,
    stats: LinkStats,
}

impl RobotLink<Box<dyn serialport::SerialPort>> {
    /// Opens a serial port 8N1, no flow control, at `baud`, polling every 20 ms (at most the ACK
    /// timeout).
    pub fn open(path: &str, baud: u32, config: LinkConfig) -> Result<Self, LinkError> {
        let poll = config.ack_timeout.min(Duration::from_millis(20));
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(poll)
            .open()
            .map_err(|e| LinkError::Open { port: path.to_string(), message: e.to_string() })?;
        Ok(Self::new(port, config))
    }
}

impl<T: Read + Write> RobotLink<T> {
    /// A link over `io` (whose reads must time out; see the crate doc).
    pub fn new(io: T, config: LinkConfig) -> Self {
        Self { io, config, next_seq: 0, buffer: Vec::with_capacity(config.max_line), stats: LinkStats::default() }
    }

    /// The sequence number the next pick will carry.
    pub fn next_seq(&self) -> u16 {
        self.next_seq
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The transport.
    pub fn get_mut(&mut self) -> &mut T {
        &mut self.io
    }

    /// Sends one pick and waits for its ACK (with resends); returns its sequence number.
    pub fn send(&mut self, pick: &Pick) -> Result<u16, LinkError> {
        let seq = self.next_seq;
        let frame = encode_frame(seq, pick)?;
        self.next_seq = self.next_seq.wrapping_add(1);
        let attempts = self.config.retries + 1;
        let mut last = String::from("timeout");
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.resends += 1;
            }
            self.io
                .write_all(frame.as_bytes())
                .and_then(|_| self.io.flush())
                .map_err(|source| LinkError::Io { seq, source })?;
            self.stats.frames_sent += 1;
            match self.wait_for_ack(seq)? {
                Ok(()) => return Ok(seq),
                Err(heard) => last = heard,
            }
        }
        Err(LinkError::NoAck { seq, attempts, timeout_ms: self.config.ack_timeout.as_millis() as u64, last })
    }

    /// Reads reply lines until the ACK of `seq` (Ok), a NAK of `seq` or the deadline (Err with
    /// what was heard).
    fn wait_for_ack(&mut self, seq: u16) -> Result<Result<(), String>, LinkError> {
        let deadline = Instant::now() + self.config.ack_timeout;
        let mut heard: Option<String> = None;
        let mut byte = [0u8; 64];
        loop {
            // Complete lines already buffered.
            while let Some(end) = self.buffer.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.buffer.drain(..=end).collect();
                let text = String::from_utf8_lossy(&line).trim().to_string();
                if text.is_empty() {
                    continue;
                }
                match parse_reply(&text) {
                    Some(Reply::Ack(s)) if s == seq => return Ok(Ok(())),
                    Some(Reply::Nak(s, reason)) if s == seq => {
                        self.stats.naks += 1;
                        return Ok(Err(format!("NAK {reason}")));
                    }
                    _ => {
                        self.stats.garbage_lines += 1;
                        heard = Some(format!("garbage {:?}", truncate(&text, 40)));
                    }
                }
            }
            if self.buffer.len() > self.config.max_line {
                self.stats.garbage_lines += 1;
                heard = Some(format!("garbage: {} bytes without a line end", self.buffer.len()));
                self.buffer.clear();
            }
            if Instant::now() >= deadline {
                self.stats.timeouts += 1;
                return Ok(Err(heard.map_or_else(|| "timeout".to_string(), |h| format!("timeout after {h}"))));
            }
            match self.io.read(&mut byte) {
                Ok(0) => return Err(LinkError::Disconnected { seq }),
                Ok(n) => self.buffer.extend_from_slice(&byte[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                    if e.kind() == ErrorKind::WouldBlock {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                }
                Err(source) => return Err(LinkError::Io { seq, source }),
            }
        }
    }
}

fn truncate(text: &str, n: usize) -> String {
    text.chars().take(n).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pick() -> Pick {
        Pick {
            part_id: 12,
            target: RigidTransform::from_translation(sightline_geometry::Vector3::new(0.35, -0.1205, 0.0042)),
            approach: None,
        }
    }

    #[test]
    fn frame_round_trips_with_checksum() {
        let line = encode_frame(7, &pick()).unwrap();
        assert!(line.starts_with("$7,12,350.00,-120.50,4.20,1.000000,0.000000,0.000000,0.000000*"), "{line}");
        assert!(line.ends_with("\r\n"));
        let decoded = decode_frame(&line).unwrap();
        assert_eq!(decoded.seq, 7);
        assert_eq!(decoded.part_id, 12);
        assert_eq!(decoded.target[0], 350.0);
        assert!(decoded.approach.is_none());
        let corrupted = line.replacen("350.00", "351.00", 1);
        assert!(decode_frame(&corrupted).unwrap_err().to_string().contains("checksum"));
    }

    #[test]
    fn checksum_is_nmea_xor() {
        // A classic NMEA sentence body and its published checksum.
        assert_eq!(checksum(b"GPGLL,5300.97914,N,00259.98174,E,125926,A"), 0x28);
    }

    #[test]
    fn replies_parse() {
        assert_eq!(parse_reply("ACK 3\r\n"), Some(Reply::Ack(3)));
        assert_eq!(parse_reply("NAK 3 out of reach"), Some(Reply::Nak(3, "out of reach".into())));
        assert_eq!(parse_reply("ACK x"), None);
        assert_eq!(parse_reply("hello"), None);
        assert_eq!(parse_reply("ACK 3 extra"), None);
    }

    #[test]
    fn non_finite_pose_is_refused() {
        let mut p = pick();
        p.target = RigidTransform::from_translation(sightline_geometry::Vector3::new(f64::NAN, 0.0, 0.0));
        assert!(matches!(encode_frame(0, &p), Err(LinkError::BadPick { part_id: 12, .. })));
    }
}

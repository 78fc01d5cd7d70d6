//! The request/reply protocol spoken on the TCP port: parsing one line into a [`Request`] and
//! formatting one [`Reply`] into one line. Both are pure functions; `docs/PROTOCOL.md` is the
//! reference for the grammar, the error codes and the reply fields.
//!
//! A line is ASCII text (a JSON line when its first non-blank byte is `{`), at most
//! [`MAX_LINE`] bytes before its `\n`; one trailing `\r` is ignored. Text requests are
//! `[SEQ] COMMAND ARGS…`; the reply starts with the same `SEQ` when the request had one, then
//! `OK` or `ERR CODE`.

use serde::{Deserialize, Serialize};
use sightline_contract::{TargetQuery, TargetReport};
use sightline_geometry::PoseFormat;
use std::fmt::{self, Write as _};

/// The longest line accepted, in bytes before the `\n` (a trailing `\r` counts).
pub const MAX_LINE: usize = 4096;

/// Longest free-text reason or message put on a text reply line.
const MAX_TEXT: usize = 200;

/// How a request was written, and so how its reply is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// `17 LOCATE labware 8` → `17 OK LOCATE …`.
    Text,
    /// `{"seq":17,"cmd":"locate",…}` → `{"seq":17,"ok":true,…}`.
    Json,
}

/// What the robot intends to do with the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Report the target whatever its state.
    Locate,
    /// Grasp the target (seed 000: pick labware N): answered `OK` only when it is actionable.
    Grasp,
    /// Place onto the target (seed 000: put into holder N): answered `OK` only when actionable.
    Place,
}

impl Task {
    /// Upper-case name, as on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Locate => "LOCATE",
            Self::Grasp => "GRASP",
            Self::Place => "PLACE",
        }
    }
}

/// Which targets a locate request names; `kind` is `None` in `GRASP 8` / `PLACE 3`, where the
/// application's kind for the command applies (its `Roles`, or the server's override).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// One target.
    One {
        /// Its kind, if given.
        kind: Option<String>,
        /// Its id.
        id: u32,
    },
    /// Every target of a kind (JSON `locate` only).
    Kind(String),
    /// Every target (JSON `locate` only).
    All,
}

impl Target {
    /// The query for the locator, with `default_kind` where the request named none; `None`
    /// when it named none and there is no default.
    pub fn resolve(&self, default_kind: Option<&str>) -> Option<TargetQuery> {
        match self {
            Self::One { kind, id } => {
                let kind = kind.clone().or_else(|| default_kind.map(str::to_string))?;
                Some(TargetQuery::One { kind, id: *id })
            }
            Self::Kind(kind) => Some(TargetQuery::Kind(kind.clone())),
            Self::All => Some(TargetQuery::All),
        }
    }
}

/// One parsed command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// Liveness: `OK PONG`.
    Ping,
    /// Server, source and connection state.
    Status,
    /// The list of commands.
    Help,
    /// Ends the connection after the reply.
    Quit,
    /// Pose encoding for the rest of this connection.
    Format(PoseFormat),
    /// The shared token.
    Auth(String),
    /// Locate, grasp or place.
    Locate {
        /// Locate, grasp or place.
        task: Task,
        /// Which target(s).
        target: Target,
        /// Wait for a frame newer than the one current when the request arrived.
        next: bool,
    },
}

/// A request's sequence number as the robot wrote it: its value, and the number of digits it was
/// written with, so that the reply echoes `007` as `007`. JSON requests carry a number, echoed as
/// one. Two are equal when their numbers are.
#[derive(Debug, Clone, Copy)]
pub struct Seq {
    value: u32,
    digits: u8,
}

impl Seq {
    /// The number.
    pub fn value(&self) -> u32 {
        self.value
    }
}

impl PartialEq for Seq {
    fn eq(&self, other: &Self) -> bool {
        self.value == other.value
    }
}

impl Eq for Seq {}

impl From<u32> for Seq {
    fn from(value: u32) -> Self {
        Self { value, digits: 0 }
    }
}

impl fmt::Display for Seq {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:0width$}", self.value, width = usize::from(self.digits))
    }
}

impl Serialize for Seq {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u32(self.value)
    }
}

/// A parsed request line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// Sequence number, echoed in the reply.
    pub seq: Option<Seq>,
    /// Text or JSON.
    pub mode: Mode,
    /// The command.
    pub command: Command,
}

/// Error codes, the word after `ERR` (table in `docs/PROTOCOL.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum ErrorCode {
    /// Blank line, or a sequence number and nothing else.
    Empty,
    /// Bytes that are not printable ASCII (control characters, NUL, UTF-8, binary).
    BadLine,
    /// More than the line limit before the `\n`.
    LineTooLong,
    /// A leading number that does not fit in 32 bits.
    BadSeq,
    /// A command word the server does not know.
    UnknownCommand,
    /// A required argument is missing (`LOCATE labware`).
    MissingArg,
    /// An argument that does not parse (`LOCATE labware x`, `FORMAT yaskawa`, an extra word).
    BadArg,
    /// A JSON line that does not parse or has unknown fields.
    BadJson,
    /// A command before `AUTH` on a server with a token.
    AuthRequired,
    /// A wrong token; the connection is closed.
    AuthFailed,
    /// The source has produced no frame yet.
    NoFrame,
    /// No new frame within the wait limit (`NEXT`).
    Timeout,
    /// The answer's frame is older than the maximum age while the source is live: the camera has
    /// stopped giving frames.
    StaleFrame,
    /// The frame source is failing (its last poll gave an error, named in the message).
    SourceFailed,
    /// The application does not know this kind or id.
    UnknownTarget,
    /// The frame lacks what the application needs (depth, a camera).
    BadFrame,
    /// The application failed on this frame.
    LocateFailed,
    /// `GRASP`/`PLACE` on a target the robot must not act on; the state and reason follow.
    NotActionable,
    /// The server has its maximum number of clients; the connection is closed.
    Busy,
    /// No request within the idle timeout; the connection is closed.
    IdleTimeout,
    /// The audit record of a reply with poses could not be written: the poses are withheld.
    Audit,
    /// A server fault (the application panicked); the server keeps serving.
    Internal,
}

impl ErrorCode {
    /// Every code, in the order of the table in `docs/PROTOCOL.md`.
    pub const ALL: [ErrorCode; 22] = [
        Self::Empty,
        Self::BadLine,
        Self::LineTooLong,
        Self::BadSeq,
        Self::UnknownCommand,
        Self::MissingArg,
        Self::BadArg,
        Self::BadJson,
        Self::AuthRequired,
        Self::AuthFailed,
        Self::NoFrame,
        Self::Timeout,
        Self::StaleFrame,
        Self::SourceFailed,
        Self::UnknownTarget,
        Self::BadFrame,
        Self::LocateFailed,
        Self::NotActionable,
        Self::Busy,
        Self::IdleTimeout,
        Self::Audit,
        Self::Internal,
    ];

    /// The code as written on the wire.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Empty => "EMPTY",
            Self::BadLine => "BAD_LINE",
            Self::LineTooLong => "LINE_TOO_LONG",
            Self::BadSeq => "BAD_SEQ",
            Self::UnknownCommand => "UNKNOWN_COMMAND",
            Self::MissingArg => "MISSING_ARG",
            Self::BadArg => "BAD_ARG",
            Self::BadJson => "BAD_JSON",
            Self::AuthRequired => "AUTH_REQUIRED",
            Self::AuthFailed => "AUTH_FAILED",
            Self::NoFrame => "NO_FRAME",
            Self::Timeout => "TIMEOUT",
            Self::StaleFrame => "STALE_FRAME",
            Self::SourceFailed => "SOURCE_FAILED",
            Self::UnknownTarget => "UNKNOWN_TARGET",
            Self::BadFrame => "BAD_FRAME",
            Self::LocateFailed => "LOCATE_FAILED",
            Self::NotActionable => "NOT_ACTIONABLE",
            Self::Busy => "BUSY",
            Self::IdleTimeout => "IDLE_TIMEOUT",
            Self::Audit => "AUDIT",
            Self::Internal => "INTERNAL",
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A line that is not a valid request; its reply is `[SEQ] ERR CODE message`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{code} {message}")]
pub struct ProtocolError {
    /// The request's sequence number, when it could be read.
    pub seq: Option<Seq>,
    /// How to write the reply.
    pub mode: Mode,
    /// The code.
    pub code: ErrorCode,
    /// What is wrong, with the offending text (none of it when `secret`).
    pub message: String,
    /// The line may carry the shared token ([`names_the_token`]): it is neither logged nor
    /// echoed.
    pub secret: bool,
}

impl ProtocolError {
    fn text(seq: Option<Seq>, code: ErrorCode, message: impl Into<String>) -> Self {
        Self { seq, mode: Mode::Text, code, message: message.into(), secret: false }
    }

    /// This error for a line that may carry the token: the message quotes nothing of it.
    pub(crate) fn hiding_the_line(self) -> Self {
        let message = "a malformed request that names the token; send AUTH <token> alone on its line \
                       (the line is neither logged nor echoed)"
            .to_string();
        Self { message, secret: true, ..self }
    }

    /// The reply to send for this error.
    pub fn reply(&self) -> Reply {
        Reply::Error { code: self.code, message: self.message.clone() }
    }
}

/// Parses one line (without its `\n`; a trailing `\r` is ignored), at most [`MAX_LINE`] bytes.
pub fn parse_request(line: &[u8]) -> Result<Request, ProtocolError> {
    parse_request_limited(line, MAX_LINE)
}

/// True when a line may carry the shared token: it names `auth` or `token` anywhere, in any
/// case. Such a line that does not parse is neither logged nor echoed.
pub fn names_the_token(line: &[u8]) -> bool {
    let lower = line.to_ascii_lowercase();
    [&b"auth"[..], b"token"].iter().any(|word| lower.windows(word.len()).any(|w| w == *word))
}

/// [`parse_request`] with another line limit.
pub fn parse_request_limited(line: &[u8], max_line: usize) -> Result<Request, ProtocolError> {
    parse_line(line, max_line).map_err(|e| if names_the_token(line) { e.hiding_the_line() } else { e })
}

fn parse_line(line: &[u8], max_line: usize) -> Result<Request, ProtocolError> {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.len() > max_line {
        return Err(ProtocolError::text(
            None,
            ErrorCode::LineTooLong,
            format!("line of {} bytes, limit {max_line}", line.len()),
        ));
    }
    if let Some(at) = line.iter().position(|&b| !(b == b'\t' || (0x20..0x7f).contains(&b))) {
        return Err(ProtocolError::text(
            None,
            ErrorCode::BadLine,
            format!("byte 0x{:02x} at {at}: requests are printable ASCII", line[at]),
        ));
    }
    // Printable ASCII is valid UTF-8.
    let text = String::from_utf8_lossy(line);
    let text = text.trim();
    if text.starts_with('{') {
        return parse_json(text);
    }
    let mut words = text.split_ascii_whitespace().peekable();
    let seq = match words.peek() {
        Some(word) if word.bytes().all(|b| b.is_ascii_digit()) => {
            let too_long =
                || ProtocolError::text(None, ErrorCode::BadSeq, format!("sequence number {word} exceeds {}", u32::MAX));
            let value = word.parse::<u32>().map_err(|_| too_long())?;
            let digits = u8::try_from(word.len()).map_err(|_| too_long())?;
            words.next();
            Some(Seq { value, digits })
        }
        _ => None,
    };
    let err = |code, message: String| ProtocolError::text(seq, code, message);
    let Some(word) = words.next() else {
        return Err(err(ErrorCode::Empty, "no command".into()));
    };
    let name = word.to_ascii_uppercase();
    let args: Vec<&str> = words.collect();
    let no_args = |command: Command| match args.first() {
        None => Ok(command),
        Some(extra) => Err(err(ErrorCode::BadArg, format!("{name} takes no argument, got {}", clip(extra)))),
    };
    let command = match name.as_str() {
        "PING" => no_args(Command::Ping)?,
        "STATUS" => no_args(Command::Status)?,
        "HELP" => no_args(Command::Help)?,
        "QUIT" | "BYE" => no_args(Command::Quit)?,
        "FORMAT" => match args.as_slice() {
            [] => return Err(err(ErrorCode::MissingArg, "FORMAT needs abb, kuka, fanuc, ur or ros".into())),
            [format] => Command::Format(parse_format(format).map_err(|m| err(ErrorCode::BadArg, m))?),
            [_, extra, ..] => return Err(err(ErrorCode::BadArg, format!("unexpected {}", clip(extra)))),
        },
        "AUTH" => match args.as_slice() {
            [] => return Err(err(ErrorCode::MissingArg, "AUTH needs the token".into())),
            [token] => Command::Auth((*token).to_string()),
            [_, extra, ..] => return Err(err(ErrorCode::BadArg, format!("unexpected {}", clip(extra)))),
        },
        "LOCATE" | "GRASP" | "PLACE" => {
            let task = match name.as_str() {
                "LOCATE" => Task::Locate,
                "GRASP" => Task::Grasp,
                _ => Task::Place,
            };
            parse_locate(task, &args).map_err(|(code, message)| err(code, message))?
        }
        _ => return Err(err(ErrorCode::UnknownCommand, format!("{} (try HELP)", clip(word)))),
    };
    Ok(Request { seq, mode: Mode::Text, command })
}

fn parse_locate(task: Task, args: &[&str]) -> Result<Command, (ErrorCode, String)> {
    let name = task.name();
    let (first, rest) = match args.split_first() {
        Some(split) => split,
        None if task == Task::Locate => return Err((ErrorCode::MissingArg, format!("{name} needs KIND ID"))),
        None => return Err((ErrorCode::MissingArg, format!("{name} needs [KIND] ID"))),
    };
    let (kind, rest) = if first.bytes().all(|b| b.is_ascii_digit()) && task != Task::Locate {
        (None, args)
    } else {
        (Some(parse_kind(first)?), rest)
    };
    let (id_text, rest) = rest
        .split_first()
        .ok_or_else(|| (ErrorCode::MissingArg, format!("{name} {}: missing ID", kind.as_deref().unwrap_or(""))))?;
    let id = parse_id(id_text)?;
    let next = match rest {
        [] => false,
        [word] if word.eq_ignore_ascii_case("NEXT") => true,
        [word, ..] => {
            return Err((ErrorCode::BadArg, format!("unexpected {} (only NEXT may follow the id)", clip(word))));
        }
    };
    Ok(Command::Locate { task, target: Target::One { kind, id }, next })
}

fn parse_kind(text: &str) -> Result<String, (ErrorCode, String)> {
    let valid = text.len() <= 32
        && text.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        && text.bytes().any(|b| b.is_ascii_alphabetic());
    if valid {
        Ok(text.to_ascii_lowercase())
    } else {
        Err((ErrorCode::BadArg, format!("kind {} is not a word of letters, digits, _ or -", clip(text))))
    }
}

fn parse_id(text: &str) -> Result<u32, (ErrorCode, String)> {
    if !text.bytes().all(|b| b.is_ascii_digit()) {
        return Err((ErrorCode::BadArg, format!("id {} is not a whole number", clip(text))));
    }
    text.parse::<u32>().map_err(|_| (ErrorCode::BadArg, format!("id {} exceeds {}", clip(text), u32::MAX)))
}

fn parse_format(text: &str) -> Result<PoseFormat, String> {
    text.parse::<PoseFormat>().map_err(|_| format!("format {} (expected abb, kuka, fanuc, ur or ros)", clip(text)))
}

/// A JSON request line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonRequest {
    #[serde(default)]
    seq: Option<u32>,
    cmd: String,
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    id: Option<u32>,
    #[serde(default)]
    next: bool,
    #[serde(default)]
    format: Option<String>,
    #[serde(default)]
    token: Option<String>,
}

fn parse_json(text: &str) -> Result<Request, ProtocolError> {
    let json_err = |seq, code, message: String| ProtocolError { seq, mode: Mode::Json, code, message, secret: false };
    let request: JsonRequest = match serde_json::from_str(text) {
        Ok(request) => request,
        Err(e) => {
            // Echo the sequence number if the line has a readable one.
            let seq = serde_json::from_str::<serde_json::Value>(text)
                .ok()
                .and_then(|v| v.get("seq").and_then(serde_json::Value::as_u64))
                .and_then(|s| u32::try_from(s).ok())
                .map(Seq::from);
            return Err(json_err(seq, ErrorCode::BadJson, e.to_string()));
        }
    };
    let seq = request.seq.map(Seq::from);
    let err = |code, message: String| json_err(seq, code, message);
    let kind = request.kind.as_deref().map(parse_kind).transpose().map_err(|(c, m)| err(c, m))?;
    let cmd = request.cmd.to_ascii_lowercase();
    let task = match cmd.as_str() {
        "locate" => Some(Task::Locate),
        "grasp" => Some(Task::Grasp),
        "place" => Some(Task::Place),
        _ => None,
    };
    let command = match (cmd.as_str(), task) {
        ("ping", _) => Command::Ping,
        ("status", _) => Command::Status,
        ("help", _) => Command::Help,
        ("quit" | "bye", _) => Command::Quit,
        ("format", _) => {
            let format =
                request.format.ok_or_else(|| err(ErrorCode::MissingArg, "format: missing \"format\"".into()))?;
            Command::Format(parse_format(&format).map_err(|m| err(ErrorCode::BadArg, m))?)
        }
        ("auth", _) => {
            Command::Auth(request.token.ok_or_else(|| err(ErrorCode::MissingArg, "auth: missing \"token\"".into()))?)
        }
        (_, Some(task)) => {
            let target = match (kind, request.id, task) {
                (kind, Some(id), _) => Target::One { kind, id },
                (Some(kind), None, Task::Locate) => Target::Kind(kind),
                (None, None, Task::Locate) => Target::All,
                (_, None, _) => return Err(err(ErrorCode::MissingArg, format!("{cmd}: missing \"id\""))),
            };
            Command::Locate { task, target, next: request.next }
        }
        _ => return Err(err(ErrorCode::UnknownCommand, format!("{} (try help)", clip(&request.cmd)))),
    };
    Ok(Request { seq, mode: Mode::Json, command })
}

/// Server and connection state for `STATUS`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusInfo {
    /// The application's name.
    pub task: String,
    /// The frame source.
    pub source: String,
    /// Index of the newest frame, if any.
    pub frame_index: Option<usize>,
    /// Age of the newest frame, ms.
    pub frame_age_ms: Option<f64>,
    /// Frames received from the source so far.
    pub frames: u64,
    /// Connected clients.
    pub clients: usize,
    /// Requests answered since start.
    pub requests: u64,
    /// Locator runs since start (the rest came from the cache).
    pub locates: u64,
    /// Audit records that could not be written since start (a full disk, a stalled sink).
    pub audit_errors: u64,
    /// This connection's pose format.
    pub format: PoseFormat,
    /// The source's last error, if it has not produced a frame since.
    pub source_error: Option<String>,
}

/// The answer to one locate, grasp or place request.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Located {
    /// Locate, grasp or place.
    pub task: Task,
    /// Index of the frame it was computed on.
    pub frame_index: usize,
    /// Age of that frame when the reply was made, ms: time since the server received it.
    pub frame_age_ms: f64,
    /// Wall time of the application on that frame, ms (the same for every client it served).
    pub recognition_ms: f64,
    /// True when this request did not run the application itself: the report came from the
    /// background locate of the frame or from another request on the same frame.
    pub cached: bool,
    /// The targets asked for (exactly one for a text request).
    pub targets: Vec<TargetReport>,
    /// The application's per-stage timings, ms.
    pub timings_ms: Vec<(String, f64)>,
}

/// One reply.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// `OK PONG`.
    Pong,
    /// `OK STATUS key=value…`.
    Status(StatusInfo),
    /// `OK FORMAT name`.
    Format(PoseFormat),
    /// `OK AUTH`.
    Auth,
    /// `OK BYE`; the connection closes.
    Bye,
    /// `OK HELP` and the command words.
    Help,
    /// A located target.
    Located(Located),
    /// `ERR CODE message`.
    Error {
        /// The code.
        code: ErrorCode,
        /// Free text.
        message: String,
    },
}

impl Reply {
    /// The code word: `OK` or the error code.
    pub fn code(&self) -> &'static str {
        match self {
            Self::Error { code, .. } => code.as_str(),
            _ => "OK",
        }
    }
}

/// The command words, as listed by `HELP`.
pub const COMMANDS: [&str; 9] = ["PING", "STATUS", "FORMAT", "AUTH", "LOCATE", "GRASP", "PLACE", "HELP", "QUIT"];

/// Formats `reply` as one line (without the `\n`). `format` encodes poses.
pub fn format_reply(seq: Option<Seq>, mode: Mode, reply: &Reply, format: PoseFormat) -> String {
    match mode {
        Mode::Text => format_text(seq, reply, format),
        Mode::Json => format_json(seq, reply, format),
    }
}

fn format_text(seq: Option<Seq>, reply: &Reply, format: PoseFormat) -> String {
    let mut out = String::with_capacity(128);
    if let Some(seq) = seq {
        let _ = write!(out, "{seq} ");
    }
    match reply {
        Reply::Error { code, message } => {
            let _ = write!(out, "ERR {code}");
            push_free_text(&mut out, message);
            return out;
        }
        _ => out.push_str("OK "),
    }
    match reply {
        Reply::Pong => out.push_str("PONG"),
        Reply::Auth => out.push_str("AUTH"),
        Reply::Bye => out.push_str("BYE"),
        Reply::Format(f) => {
            let _ = write!(out, "FORMAT {f}");
        }
        Reply::Help => {
            out.push_str("HELP");
            for word in COMMANDS {
                out.push(' ');
                out.push_str(word);
            }
        }
        Reply::Status(s) => {
            let or_dash = |v: Option<String>| v.unwrap_or_else(|| "-".to_string());
            let _ = write!(
                out,
                "STATUS task={} frame={} frame_age_ms={} frames={} clients={} requests={} locates={} audit_errors={} \
                 format={} source={}",
                word(&s.task),
                or_dash(s.frame_index.map(|i| i.to_string())),
                or_dash(s.frame_age_ms.map(|a| format!("{a:.0}"))),
                s.frames,
                s.clients,
                s.requests,
                s.locates,
                s.audit_errors,
                s.format,
                word(&s.source),
            );
            if let Some(error) = &s.source_error {
                let _ = write!(out, " source_error={}", word(error));
            }
        }
        Reply::Located(located) => match located.targets.as_slice() {
            [target] => push_target_text(&mut out, located, target, format),
            targets => {
                let _ = write!(out, "{} {} targets (use JSON for several)", located.task.name(), targets.len());
            }
        },
        Reply::Error { .. } => {}
    }
    out
}

/// `TASK kind id state actionable score format v1..vn recognition_ms frame_index frame_age_ms
/// reason…`
fn push_target_text(out: &mut String, located: &Located, target: &TargetReport, format: PoseFormat) {
    let _ = write!(
        out,
        "{} {} {} {} {} {:.3} {format}",
        located.task.name(),
        word(&target.kind),
        target.id,
        word(&target.state),
        u8::from(target.actionable),
        finite_or_zero(target.score),
    );
    match &target.pose {
        Some(pose) => {
            let _ = write!(out, " {}", format.encode(pose));
        }
        None => (0..format.value_count()).for_each(|_| out.push_str(" -")),
    }
    let _ = write!(
        out,
        " {:.1} {} {:.0}",
        finite_or_zero(located.recognition_ms),
        located.frame_index,
        finite_or_zero(located.frame_age_ms)
    );
    push_free_text(out, &target.reason);
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// Appends ` text` made printable ASCII and clipped to [`MAX_TEXT`] characters.
fn push_free_text(out: &mut String, text: &str) {
    let text = ascii(text);
    let text = text.trim();
    if !text.is_empty() {
        out.push(' ');
        out.push_str(&clip_to(text, MAX_TEXT));
    }
}

/// Printable ASCII: anything else becomes `?`, whitespace a space.
fn ascii(text: &str) -> String {
    text.chars()
        .map(|c| match c {
            ' '..='~' => c,
            c if c.is_whitespace() => ' ',
            _ => '?',
        })
        .collect()
}

/// One token: printable ASCII without spaces (`-` when empty).
fn word(text: &str) -> String {
    let w: String = ascii(text).chars().map(|c| if c == ' ' { '_' } else { c }).collect();
    if w.is_empty() { "-".to_string() } else { clip_to(&w, MAX_TEXT) }
}

fn clip_to(text: &str, max: usize) -> String {
    if text.len() <= max { text.to_string() } else { format!("{}...", &text[..text.floor_char_boundary(max)]) }
}

/// Offending text quoted in an error message: printable and at most 40 characters.
fn clip(text: &str) -> String {
    format!("{:?}", clip_to(&ascii(text), 40))
}

#[derive(Serialize)]
struct JsonTarget<'a> {
    #[serde(flatten)]
    target: &'a TargetReport,
    /// `pose` in the connection's format.
    pose_encoded: Option<Vec<f64>>,
    /// `approach_pose` in the connection's format.
    approach_encoded: Option<Vec<f64>>,
}

fn format_json(seq: Option<Seq>, reply: &Reply, format: PoseFormat) -> String {
    use serde_json::{Value, json};
    let mut value = match reply {
        Reply::Error { code, message } => json!({ "ok": false, "code": code, "message": message }),
        Reply::Pong => json!({ "ok": true, "cmd": "ping", "reply": "pong" }),
        Reply::Auth => json!({ "ok": true, "cmd": "auth" }),
        Reply::Bye => json!({ "ok": true, "cmd": "quit" }),
        Reply::Format(f) => json!({ "ok": true, "cmd": "format", "format": f }),
        Reply::Help => json!({ "ok": true, "cmd": "help", "commands": COMMANDS }),
        Reply::Status(s) => json!({ "ok": true, "cmd": "status", "status": s }),
        Reply::Located(located) => {
            let encode = |pose: &Option<sightline_geometry::RigidTransform>| {
                pose.as_ref().map(|p| format.encode(p).values.iter().copied().map(finite_or_zero).collect())
            };
            let targets: Vec<JsonTarget<'_>> = located
                .targets
                .iter()
                .map(|target| JsonTarget {
                    target,
                    pose_encoded: encode(&target.pose),
                    approach_encoded: encode(&target.approach_pose),
                })
                .collect();
            let timings: serde_json::Map<String, Value> =
                located.timings_ms.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
            json!({
                "ok": true,
                "cmd": located.task.name().to_ascii_lowercase(),
                "frame_index": located.frame_index,
                "frame_age_ms": finite_or_zero(located.frame_age_ms),
                "recognition_ms": located.recognition_ms,
                "cached": located.cached,
                "format": format,
                "targets": targets,
                "timings_ms": timings,
            })
        }
    };
    if let (Some(seq), Value::Object(map)) = (seq, &mut value) {
        map.insert("seq".to_string(), json!(seq));
    }
    // serde_json escapes every non-ASCII character only on request: do it so replies stay ASCII.
    ascii_json(&value.to_string())
}

/// Escapes non-ASCII characters of a JSON text as `\uXXXX` (inside strings, the only place
/// they can be).
fn ascii_json(text: &str) -> String {
    if text.is_ascii() {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len() + 16);
    for c in text.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for unit in c.encode_utf16(&mut units) {
                let _ = write!(out, "\\u{unit:04x}");
            }
        }
    }
    out
}

#[cfg(test)]
mod tests;

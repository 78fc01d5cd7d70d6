//! One request to one reply, whatever carried it (a TCP line, a Zenoh query): authentication,
//! the commands, the engine, and the audit and dashboard record of the exchange. The
//! transports only frame bytes and send the reply.

use crate::audit::{AuditRecord, Sent, show_bytes};
use crate::protocol::{Command, ErrorCode, Located, Mode, ProtocolError, Reply, Seq, StatusInfo, Task, format_reply};
use crate::{ServerConfig, Shared};
use sightline_geometry::PoseFormat;
use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::PoisonError;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// The state a request may change: per connection on TCP, per query on Zenoh.
pub(crate) struct Session {
    pub format: PoseFormat,
    pub authed: bool,
    /// The client's address, for the wrong-token backoff (`None`: no backoff applies).
    pub peer: Option<IpAddr>,
}

impl Session {
    /// A new connection's state: the default format, authenticated when there is no token.
    pub fn new(config: &ServerConfig) -> Self {
        Self { format: config.default_format, authed: config.token.is_none(), peer: None }
    }
}

/// Wrong tokens free of delay per address.
const FREE_GUESSES: u32 = 3;
/// The delay after the first wrong token past the free ones; each further one doubles it.
const FIRST_BACKOFF: Duration = Duration::from_millis(250);
/// The longest delay: past it, a guess every 4 s at most per address.
const MAX_BACKOFF: Duration = Duration::from_secs(4);
/// Addresses remembered before the ones whose delay is long over are forgotten.
const REMEMBERED_PEERS: usize = 1024;

/// Wrong tokens per address: after [`FREE_GUESSES`], every `AUTH` from that address waits
/// [`FIRST_BACKOFF`], doubling with each further wrong one up to [`MAX_BACKOFF`]; an `AUTH`
/// during the wait is refused unchecked. A right token clears the address.
#[derive(Debug, Default)]
pub(crate) struct AuthFailures {
    peers: HashMap<IpAddr, PeerFailures>,
}

#[derive(Debug, Clone, Copy)]
struct PeerFailures {
    wrong: u32,
    /// No `AUTH` from the address is checked before this.
    until: Instant,
}

impl AuthFailures {
    /// How long `peer` must still wait before its next `AUTH` is checked.
    fn wait(&self, peer: IpAddr, now: Instant) -> Option<Duration> {
        self.peers.get(&peer).map(|f| f.until.saturating_duration_since(now)).filter(|wait| !wait.is_zero())
    }

    /// Counts a wrong token from `peer`; the delay it now has to wait, if any.
    fn wrong(&mut self, peer: IpAddr, now: Instant) -> Option<Duration> {
        if self.peers.len() >= REMEMBERED_PEERS {
            self.peers.retain(|_, f| now.saturating_duration_since(f.until) < MAX_BACKOFF);
        }
        let failures = self.peers.entry(peer).or_insert(PeerFailures { wrong: 0, until: now });
        failures.wrong = failures.wrong.saturating_add(1);
        let past_free = failures.wrong.checked_sub(FREE_GUESSES + 1)?;
        let delay = FIRST_BACKOFF.saturating_mul(1u32 << past_free.min(16)).min(MAX_BACKOFF);
        failures.until = now + delay;
        Some(delay)
    }

    fn right(&mut self, peer: IpAddr) {
        self.peers.remove(&peer);
    }
}

/// Checks `token` from `peer` against the server's, with the backoff; the reply's error
/// message when refused.
fn check_token(shared: &Shared, peer: Option<IpAddr>, token: &str, expected: &str) -> Result<(), String> {
    const WRONG: &str = "wrong token, closing";
    let Some(peer) = peer else {
        return if same_token(token, expected) { Ok(()) } else { Err(WRONG.to_string()) };
    };
    let now = Instant::now();
    let mut failures = shared.auth_failures.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(wait) = failures.wait(peer, now) {
        return Err(format!("too many wrong tokens from {peer}: retry in {} ms, closing", wait.as_millis().max(1)));
    }
    if same_token(token, expected) {
        failures.right(peer);
        return Ok(());
    }
    match failures.wrong(peer, now) {
        Some(delay) => Err(format!("wrong token: retry in {} ms, closing", delay.as_millis())),
        None => Err(WRONG.to_string()),
    }
}

/// What answering one request produced.
pub(crate) struct Outcome {
    pub seq: Option<Seq>,
    /// How the request was written.
    pub mode: Mode,
    pub reply: Reply,
    /// The transport ends the connection after the reply.
    pub close: bool,
    pub frame_index: Option<usize>,
    /// The request carried the token.
    pub secret: bool,
}

impl Outcome {
    fn new(seq: Option<Seq>, mode: Mode, reply: Reply) -> Self {
        Self { seq, mode, reply, close: false, frame_index: None, secret: false }
    }

    /// The reply written in `mode` with poses in `format`.
    pub fn line(&self, mode: Mode, format: PoseFormat) -> String {
        format_reply(self.seq, mode, &self.reply, format)
    }

    /// The request as logged and shown: masked when it carried or may carry the token, or holds
    /// the server's `token` anywhere.
    pub fn shown_request(&self, bytes: &[u8], max: usize, token: Option<&str>) -> String {
        let holds_token = token.is_some_and(|t| shows_token(bytes, t));
        match self.seq {
            _ if !self.secret && !holds_token => show_bytes(bytes, max),
            Some(seq) => format!("{seq} AUTH ***"),
            None => "AUTH ***".to_string(),
        }
    }

    /// Replaces a reply that gives poses with `ERR AUDIT` (its record could not be written: no
    /// pose leaves the server unrecorded); true when it did.
    pub fn withhold_pose(&mut self) -> bool {
        if !matches!(self.reply, Reply::Located(_)) {
            return false;
        }
        let message = "the audit record of this reply could not be written, so its pose is withheld".to_string();
        self.reply = Reply::Error { code: ErrorCode::Audit, message };
        true
    }

    /// The pose values a one-target reply in `mode` carries: rounded as printed on a text
    /// line, in full in JSON.
    fn pose(&self, mode: Mode, format: PoseFormat) -> Option<Vec<f64>> {
        let Reply::Located(located) = &self.reply else { return None };
        let [target] = located.targets.as_slice() else { return None };
        target.pose.as_ref().map(|p| match mode {
            Mode::Json => format.encode(p).values,
            Mode::Text => format.encode(p).to_string().split(' ').filter_map(|v| v.parse().ok()).collect(),
        })
    }
}

/// True when `text` holds `token` in any letter case (the parser lower-cases kinds, so an
/// application's error may quote the token lower-cased).
fn shows_token(text: &[u8], token: &str) -> bool {
    !token.is_empty() && text.windows(token.len()).any(|w| w.eq_ignore_ascii_case(token.as_bytes()))
}

/// Compares without stopping at the first difference.
fn same_token(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Answers one parsed (or unparsable) request; a reply that would show the server's token (an
/// application's error quoting a kind the client wrote as the token) is withheld.
pub(crate) async fn answer(
    parsed: Result<crate::Request, ProtocolError>,
    session: &mut Session,
    shared: &Shared,
) -> Outcome {
    let mut outcome = respond(parsed, session, shared).await;
    if let Some(token) = shared.config.token.as_deref()
        && shows_token(outcome.line(outcome.mode, session.format).as_bytes(), token)
    {
        let code = match &outcome.reply {
            Reply::Error { code, .. } => *code,
            _ => ErrorCode::Internal,
        };
        outcome.reply = Reply::Error { code, message: "the reply would show the token, so it is withheld".into() };
        outcome.secret = true;
    }
    outcome
}

async fn respond(parsed: Result<crate::Request, ProtocolError>, session: &mut Session, shared: &Shared) -> Outcome {
    let config = &shared.config;
    let request = match parsed {
        Ok(request) => request,
        Err(e) => {
            // A line that quotes the token in its error (the token alone on a line) is hidden too.
            let e = if config.token.as_deref().is_some_and(|t| shows_token(e.message.as_bytes(), t)) {
                e.hiding_the_line()
            } else {
                e
            };
            return Outcome { secret: e.secret, ..Outcome::new(e.seq, e.mode, e.reply()) };
        }
    };
    let (seq, mode) = (request.seq, request.mode);
    let error = |code, message: String| Reply::Error { code, message };
    if !session.authed && !matches!(request.command, Command::Auth(_) | Command::Quit) {
        return Outcome::new(seq, mode, error(ErrorCode::AuthRequired, "send AUTH <token> first".into()));
    }
    let secret = matches!(request.command, Command::Auth(_));
    let (reply, close, frame_index) = match request.command {
        Command::Ping => (Reply::Pong, false, None),
        Command::Help => (Reply::Help, false, None),
        Command::Quit => (Reply::Bye, true, None),
        Command::Format(format) => {
            session.format = format;
            (Reply::Format(format), false, None)
        }
        Command::Auth(token) => match config.token.as_deref().map(|t| check_token(shared, session.peer, &token, t)) {
            Some(Err(message)) => (error(ErrorCode::AuthFailed, message), true, None),
            _ => {
                session.authed = true;
                (Reply::Auth, false, None)
            }
        },
        Command::Status => (Reply::Status(status(shared, session.format)), false, None),
        Command::Locate { task, target, next } => {
            let roles = shared.engine.roles();
            let default_kind = match task {
                Task::Place => config.place_kind.clone().or(roles.place),
                Task::Grasp | Task::Locate => config.grasp_kind.clone().or(roles.grasp),
            };
            let located = match target.resolve(default_kind.as_deref()) {
                Some(query) => shared.engine.locate(query, next).await,
                None => Err((
                    ErrorCode::UnknownTarget,
                    format!(
                        "{} <id>: the {} application has no target kind for it; name the kind (LOCATE KIND ID)",
                        task.name(),
                        shared.engine.task_name()
                    ),
                )),
            };
            match located {
                Err((code, message)) => (error(code, message), false, None),
                Ok(answer) => {
                    let blocked =
                        (task != Task::Locate).then(|| answer.targets.iter().find(|t| !t.actionable)).flatten();
                    let reply = match blocked {
                        Some(t) => {
                            error(ErrorCode::NotActionable, format!("{} {} {}: {}", t.kind, t.id, t.state, t.reason))
                        }
                        None => Reply::Located(Located {
                            task,
                            frame_index: answer.entry.frame.index,
                            frame_age_ms: answer.entry.received.elapsed().as_secs_f64() * 1000.0,
                            recognition_ms: answer.computed.recognition_ms,
                            cached: answer.cached,
                            targets: answer.targets,
                            timings_ms: answer.computed.report.timings_ms.clone(),
                        }),
                    };
                    (reply, false, Some(answer.entry.frame.index))
                }
            }
        }
    };
    Outcome { close, frame_index, secret, ..Outcome::new(seq, mode, reply) }
}

/// Writes the audit record of one exchange (before the reply goes out: a pose a robot received
/// is always in the log), counts it and shows it on the dashboard. False when the record could
/// not be written: the caller then withholds a pose ([`Outcome::withhold_pose`]).
pub(crate) async fn record(shared: &Shared, outcome: &Outcome, sent: Sent<'_>) -> bool {
    let mut record = AuditRecord::now("exchange");
    record.client = sent.client;
    record.peer = Some(sent.peer.to_string());
    record.seq = outcome.seq.map(|seq| seq.value());
    record.request = Some(sent.request.to_string());
    record.reply = Some(sent.reply.to_string());
    record.code = Some(outcome.reply.code());
    record.frame_index = outcome.frame_index;
    record.format = Some(sent.format.name());
    record.pose = outcome.pose(sent.mode, sent.format);
    record.latency_ms = Some(sent.latency_ms);
    let written = shared.audit.write(&record).await;
    shared.requests.fetch_add(1, Ordering::Relaxed);
    crate::dashboard::exchange(shared, &sent, outcome.reply.code());
    written
}

fn status(shared: &Shared, format: PoseFormat) -> StatusInfo {
    let latest = shared.engine.latest_frame();
    StatusInfo {
        task: shared.engine.task_name().to_string(),
        source: shared.source_name.clone(),
        frame_index: latest.as_ref().map(|e| e.frame.index),
        frame_age_ms: latest.as_ref().map(|e| e.received.elapsed().as_secs_f64() * 1000.0),
        frames: shared.engine.health.frames.load(Ordering::Relaxed),
        clients: shared.clients.lock().unwrap_or_else(PoisonError::into_inner).len(),
        requests: shared.requests.load(Ordering::Relaxed),
        locates: shared.engine.locates.load(Ordering::Relaxed),
        audit_errors: shared.audit.counts.errors.load(Ordering::Relaxed),
        format,
        source_error: shared.engine.health.last_error.lock().unwrap_or_else(PoisonError::into_inner).clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrong_tokens_back_off_doubling_up_to_the_cap() {
        let mut failures = AuthFailures::default();
        let (peer, other): (IpAddr, IpAddr) = ("10.0.0.5".parse().unwrap(), "10.0.0.6".parse().unwrap());
        let now = Instant::now();
        let delays: Vec<Option<u128>> = (0..10).map(|_| failures.wrong(peer, now).map(|d| d.as_millis())).collect();
        let expected = [None, None, None, Some(250), Some(500), Some(1000), Some(2000), Some(4000), Some(4000)];
        assert_eq!(delays[..9], expected);
        assert_eq!(failures.wait(peer, now + Duration::from_secs(1)), Some(Duration::from_secs(3)));
        assert_eq!(failures.wait(peer, now + MAX_BACKOFF), None);
        assert_eq!(failures.wait(other, now), None, "another address is not held back");
        failures.right(peer);
        assert_eq!(failures.wrong(peer, now), None, "a right token starts the count again");
    }

    #[test]
    fn tokens_compare_exactly() {
        assert!(same_token("abc", "abc"));
        assert!(!same_token("abc", "abd"));
        assert!(!same_token("abc", "abcd"));
    }
}

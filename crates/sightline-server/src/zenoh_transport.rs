//! The Zenoh transport (cargo feature `zenoh`): the queryable `sightline/<cell>/locate`,
//! answering the requests of the TCP protocol through [`crate::exchange`] with the JSON-lines
//! reply, and the publisher `sightline/<cell>/detections`, putting every report the engine
//! makes. `docs/PROTOCOL.md` ("Zenoh") is the reference.

use crate::audit::Sent;
use crate::engine::LatestReport;
use crate::exchange::{self, Session};
use crate::protocol::{ErrorCode, Located, Mode, ProtocolError, Reply, Task, format_reply, parse_request_limited};
use crate::{ServerError, Shared};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::Semaphore;
use tokio::sync::broadcast::error::RecvError;
use tokio::task::JoinSet;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Publisher;
use zenoh::query::{Query, Queryable};

/// Where the server joins a Zenoh network and under which name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohConfig {
    /// The cell's name, the middle of every key: `sightline/<cell>/locate`. Letters, digits,
    /// `_`, `-` and `.`.
    pub cell: String,
    /// Endpoints to connect to (a router, another peer), e.g. `tcp/192.168.1.5:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on for other peers: `tcp/IP:PORT`, loopback unless
    /// [`crate::ServerConfig::allow_open`] (Zenoh queries carry no token).
    pub listen: Vec<String>,
    /// Multicast scouting (finding peers on the LAN by UDP multicast); off by default.
    pub multicast_scouting: bool,
}

/// Default Zenoh port, as used by `zenohd`.
pub const DEFAULT_ZENOH_PORT: u16 = 7447;

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            cell: "default".to_string(),
            connect: Vec::new(),
            listen: vec![format!("tcp/127.0.0.1:{DEFAULT_ZENOH_PORT}")],
            multicast_scouting: false,
        }
    }
}

impl ZenohConfig {
    /// The key of the locate queryable.
    pub fn locate_key(&self) -> String {
        format!("sightline/{}/locate", self.cell)
    }

    /// The key detections are published on.
    pub fn detections_key(&self) -> String {
        format!("sightline/{}/detections", self.cell)
    }

    pub(crate) fn check(&self, allow_open: bool) -> Result<(), ServerError> {
        let valid = !self.cell.is_empty()
            && self.cell.len() <= 64
            && self.cell.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
        if !valid {
            return Err(ServerError::Config(format!(
                "Zenoh cell {:?} must be 1 to 64 letters, digits, _, - or .",
                self.cell
            )));
        }
        for endpoint in &self.listen {
            if !allow_open && !is_loopback_endpoint(endpoint)? {
                return Err(ServerError::OpenZenoh { endpoint: endpoint.clone() });
            }
        }
        for endpoint in &self.connect {
            tcp_address(endpoint)?;
        }
        Ok(())
    }

    fn zenoh_config(&self) -> Result<zenoh::Config, ServerError> {
        let mut config = zenoh::Config::default();
        let json = |v: &Vec<String>| serde_json::to_string(v).unwrap_or_else(|_| "[]".to_string());
        for (key, value) in [
            ("mode", "\"peer\"".to_string()),
            ("scouting/multicast/enabled", self.multicast_scouting.to_string()),
            ("listen/endpoints", json(&self.listen)),
            ("connect/endpoints", json(&self.connect)),
        ] {
            config.insert_json5(key, &value).map_err(|e| zenoh_error("configuration", e))?;
        }
        Ok(config)
    }
}

/// `host:port` of a `tcp/host:port` endpoint (metadata after `?` or `#` dropped); only TCP is
/// built in.
fn tcp_address(endpoint: &str) -> Result<&str, ServerError> {
    let address = endpoint.strip_prefix("tcp/").ok_or_else(|| {
        ServerError::Config(format!("Zenoh endpoint {endpoint:?}: only tcp/HOST:PORT endpoints are built in"))
    })?;
    let address = address.split(['?', '#']).next().unwrap_or(address);
    match address.rsplit_once(':') {
        Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(address),
        _ => Err(ServerError::Config(format!("Zenoh endpoint {endpoint:?}: expected tcp/HOST:PORT"))),
    }
}

fn is_loopback_endpoint(endpoint: &str) -> Result<bool, ServerError> {
    let address = tcp_address(endpoint)?;
    Ok(address.parse::<SocketAddr>().is_ok_and(|a| a.ip().is_loopback())
        || address.rsplit_once(':').is_some_and(|(host, _)| host.eq_ignore_ascii_case("localhost")))
}

fn zenoh_error(what: &'static str, error: impl std::fmt::Display) -> ServerError {
    ServerError::Zenoh { what, message: error.to_string() }
}

/// An open Zenoh session with the queryable and the publisher declared.
pub(crate) struct Zenoh {
    session: zenoh::Session,
    locate_key: String,
    queryable: Queryable<FifoChannelHandler<Query>>,
    publisher: Publisher<'static>,
}

/// Opens the session and declares the queryable and the publisher.
pub(crate) async fn open(config: &ZenohConfig) -> Result<Zenoh, ServerError> {
    // Zenoh blocks in place on some calls, which tokio's current-thread runtime cannot do.
    if tokio::runtime::Handle::current().runtime_flavor() == tokio::runtime::RuntimeFlavor::CurrentThread {
        return Err(ServerError::Config("Zenoh needs tokio's multi-thread runtime".into()));
    }
    let session = zenoh::open(config.zenoh_config()?).await.map_err(|e| zenoh_error("opening the session", e))?;
    let locate_key = config.locate_key();
    let queryable = session
        .declare_queryable(locate_key.clone())
        .await
        .map_err(|e| zenoh_error("declaring the locate queryable", e))?;
    let publisher = session
        .declare_publisher(config.detections_key())
        .encoding(Encoding::APPLICATION_JSON)
        .await
        .map_err(|e| zenoh_error("declaring the detections publisher", e))?;
    Ok(Zenoh { session, locate_key, queryable, publisher })
}

enum Event {
    Stop,
    Query(Query),
    Report(Arc<LatestReport>),
}

/// Answers queries and publishes reports until shutdown, then closes the session.
pub(crate) async fn serve(zenoh: Zenoh, shared: Arc<Shared>) -> Result<(), ServerError> {
    let Zenoh { session, locate_key, queryable, publisher } = zenoh;
    let locate_key: Arc<str> = Arc::from(locate_key);
    let mut shutdown = shared.shutdown.clone();
    let mut reports = shared.engine.subscribe_reports();
    // At most as many queries in flight as TCP clients; beyond that `BUSY`.
    let permits = Arc::new(Semaphore::new(shared.config.max_clients));
    let mut queries = JoinSet::new();
    loop {
        // The select only picks: its futures borrow the shutdown flag, which may not be held
        // across the awaits below.
        let event = tokio::select! {
            _ = shutdown.wait_for(|&stop| stop) => Event::Stop,
            query = queryable.recv_async() => query.map_or(Event::Stop, Event::Query),
            report = reports.recv() => match report {
                Ok(report) => Event::Report(report),
                // A slow network: the reports it missed are gone, the next ones follow.
                Err(RecvError::Lagged(_)) => continue,
                Err(RecvError::Closed) => Event::Stop,
            },
        };
        match event {
            Event::Stop => break,
            Event::Query(query) => {
                while queries.try_join_next().is_some() {}
                match permits.clone().try_acquire_owned() {
                    Ok(permit) => {
                        queries.spawn(answer(query, locate_key.clone(), shared.clone(), permit));
                    }
                    Err(_) => {
                        let busy = Reply::Error {
                            code: ErrorCode::Busy,
                            message: format!("{} queries in flight", shared.config.max_clients),
                        };
                        let line = format_reply(None, Mode::Json, &busy, shared.config.default_format);
                        // A querier that has gone away needs no answer.
                        let _ = query.reply_err(line).encoding(Encoding::APPLICATION_JSON).await;
                    }
                }
            }
            Event::Report(report) => {
                // A failed put (the session closing) loses one detection, nothing more.
                let _ = publisher.put(detection(&report, &shared)).await;
            }
        }
    }
    while queries.join_next().await.is_some() {}
    drop((queryable, publisher));
    session.close().await.map_err(|e| zenoh_error("closing the session", e))
}

/// The request a query carries: its payload (one request line, text or JSON), or else its
/// selector parameters standing for a JSON request (`kind=labware;id=8` is
/// `{"cmd":"locate","kind":"labware","id":8}`).
fn request_bytes(query: &Query) -> Result<Vec<u8>, ProtocolError> {
    let parameters = query.parameters();
    match query.payload().filter(|p| !p.is_empty()) {
        Some(_) if !parameters.is_empty() => Err(ProtocolError {
            seq: None,
            mode: Mode::Json,
            code: ErrorCode::BadArg,
            message: "give the request as the payload or as selector parameters, not both".into(),
            secret: false,
        }),
        Some(payload) => Ok(payload.to_bytes().into_owned()),
        None => Ok(parameters_request(parameters.iter())),
    }
}

/// The JSON request of selector parameters: `cmd` defaults to `locate`; `seq` and `id` are
/// numbers, `next` a flag (`next`, `next=true`).
fn parameters_request<'a>(parameters: impl Iterator<Item = (&'a str, &'a str)>) -> Vec<u8> {
    use serde_json::{Value, json};
    let mut request = serde_json::Map::new();
    request.insert("cmd".to_string(), json!("locate"));
    for (key, value) in parameters {
        let value = match (key, value) {
            ("seq" | "id", number) => number.parse::<u64>().map_or_else(|_| json!(number), |n| json!(n)),
            ("next", "" | "true" | "1") => json!(true),
            ("next", "false" | "0") => json!(false),
            (_, text) => json!(text),
        };
        request.insert(key.to_string(), value);
    }
    Value::Object(request).to_string().into_bytes()
}

async fn answer(query: Query, locate_key: Arc<str>, shared: Arc<Shared>, _permit: tokio::sync::OwnedSemaphorePermit) {
    let started = Instant::now();
    let config = &shared.config;
    let bytes = request_bytes(&query);
    let parsed = bytes.as_ref().map_err(Clone::clone).and_then(|b| parse_request_limited(b, config.max_line));
    // One query is one session, already admitted: Zenoh's own access control guards the
    // network, not the token.
    let mut session = Session { format: config.default_format, authed: true, peer: None };
    let mut outcome = exchange::answer(parsed, &mut session, &shared).await;
    let reply = outcome.line(Mode::Json, session.format);
    let request = match &bytes {
        Ok(bytes) => outcome.shown_request(bytes, config.max_line, config.token.as_deref()),
        Err(_) => query.selector().to_string(),
    };
    let sent = Sent {
        client: None,
        peer: "zenoh",
        request: &request,
        reply: &reply,
        mode: Mode::Json,
        format: session.format,
        latency_ms: started.elapsed().as_secs_f64() * 1000.0,
    };
    let written = exchange::record(&shared, &outcome, sent).await;
    let reply = if !written && outcome.withhold_pose() { outcome.line(Mode::Json, session.format) } else { reply };
    // A querier that has gone away needs no answer.
    let _ = match outcome.reply {
        Reply::Error { .. } => query.reply_err(reply).encoding(Encoding::APPLICATION_JSON).await,
        _ => query.reply(&*locate_key, reply).encoding(Encoding::APPLICATION_JSON).await,
    };
}

/// A report as published: the JSON reply a `{"cmd":"locate"}` request would get from it.
fn detection(report: &LatestReport, shared: &Shared) -> String {
    let located = Located {
        task: Task::Locate,
        frame_index: report.entry.frame.index,
        frame_age_ms: report.entry.received.elapsed().as_secs_f64() * 1000.0,
        recognition_ms: report.computed.recognition_ms,
        cached: false,
        targets: report.computed.report.targets.clone(),
        timings_ms: report.computed.report.timings_ms.clone(),
    };
    format_reply(None, Mode::Json, &Reply::Located(located), shared.config.default_format)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_stand_for_a_json_request() {
        let request = |text: &str| {
            let bytes = parameters_request(zenoh::query::Parameters::from(text).iter());
            serde_json::from_slice::<serde_json::Value>(&bytes).expect("JSON")
        };
        assert_eq!(request("kind=labware;id=8"), serde_json::json!({"cmd":"locate","kind":"labware","id":8}));
        assert_eq!(request("seq=4;cmd=grasp;id=2;next"), serde_json::json!({"cmd":"grasp","seq":4,"id":2,"next":true}));
        assert_eq!(request("id=x")["id"], "x", "left to the parser to refuse");
        assert_eq!(request(""), serde_json::json!({"cmd":"locate"}));
    }

    #[test]
    fn endpoints_are_checked() {
        let config = |listen: &str| ZenohConfig { listen: vec![listen.to_string()], ..ZenohConfig::default() };
        assert!(config("tcp/127.0.0.1:7447").check(false).is_ok());
        assert!(config("tcp/[::1]:7447").check(false).is_ok());
        assert!(config("tcp/localhost:7447").check(false).is_ok());
        assert!(matches!(config("tcp/0.0.0.0:7447").check(false), Err(ServerError::OpenZenoh { .. })));
        assert!(config("tcp/0.0.0.0:7447").check(true).is_ok());
        assert!(matches!(config("udp/127.0.0.1:7447").check(false), Err(ServerError::Config(_))));
        assert!(matches!(config("tcp/127.0.0.1").check(false), Err(ServerError::Config(_))));
        let bad_cell = ZenohConfig { cell: "a/b".into(), ..ZenohConfig::default() };
        assert!(matches!(bad_cell.check(false), Err(ServerError::Config(_))));
        let bad_connect = ZenohConfig { connect: vec!["serial/ttyUSB0".into()], ..ZenohConfig::default() };
        assert!(matches!(bad_connect.check(false), Err(ServerError::Config(_))));
    }
}

//! The web dashboard (seed 000, Fig. 21, grown up): server address and port, connected
//! clients, the stream of commands and replies, the latest annotated frame and its per-stage
//! timings, live over server-sent events. Plain HTML and JavaScript compiled into the binary.
//!
//! Routes: `/` the page, `/api/state` a JSON snapshot, `/events` the event stream (each event
//! one JSON object with a `type`: `exchange`, `clients`, `report` or `health`), `/frame.jpg`
//! the latest picture (the annotated report when an annotate function was given, otherwise the
//! plain frame, on which the page draws the polygons and centres itself). The picture is drawn
//! and encoded once per report, however many requests ask for it at once.
//!
//! `health` (in the state and as an event when it changes) says whether a pose asked for now
//! would be refused, with the code and cause (`SOURCE_FAILED`, `STALE_FRAME`); the page then
//! shows it in red.
//!
//! Bounds: at most `max_http_connections` connections (one more gets `503` and is closed),
//! `http_header_timeout` to send a request's headers, `max_event_streams` event streams.

use crate::Shared;
use crate::audit::{AuditCounts, Sent};
use crate::engine::{FrameEntry, LatestReport};
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use futures_util::Stream;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use serde_json::json;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::{OnceCell, OwnedSemaphorePermit, Semaphore};

const PAGE: &str = include_str!("dashboard.html");
/// Exchanges kept for a page that opens late.
const HISTORY: usize = 200;
/// Longest request or reply text shown.
const SHOWN: usize = 400;
/// How often the page's health is checked for a change (a frame ages without any event).
const HEALTH_CHECK: Duration = Duration::from_millis(500);
/// The answer to a connection beyond the cap, sent without reading its request.
const FULL: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";

fn clip(text: &str) -> String {
    if text.len() <= SHOWN { text.to_string() } else { format!("{}...", &text[..text.floor_char_boundary(SHOWN)]) }
}

fn publish(shared: &Shared, event: serde_json::Value, keep: bool) {
    let text: Arc<str> = Arc::from(event.to_string());
    if keep {
        let mut history = shared.history.lock().unwrap_or_else(PoisonError::into_inner);
        if history.len() == HISTORY {
            history.pop_front();
        }
        history.push_back(text.clone());
    }
    // No receiver (no page open) is fine.
    let _ = shared.events.send(text);
}

/// Records one request and its reply for the page.
pub(crate) fn exchange(shared: &Shared, sent: &Sent<'_>, code: &str) {
    if let Some(client) = sent.client
        && let Some(info) = shared.clients.lock().unwrap_or_else(PoisonError::into_inner).get_mut(&client)
    {
        info.requests += 1;
        info.last = clip(sent.request);
    }
    let event = json!({
        "type": "exchange",
        "t_ms": shared.started.elapsed().as_secs_f64() * 1000.0,
        "client": sent.client,
        "peer": sent.peer,
        "request": clip(sent.request),
        "reply": clip(sent.reply),
        "code": code,
        "latency_ms": sent.latency_ms,
    });
    publish(shared, event, true);
}

fn clients_json(shared: &Shared) -> serde_json::Value {
    let clients = shared.clients.lock().unwrap_or_else(PoisonError::into_inner);
    json!(clients.values().collect::<Vec<_>>())
}

/// Tells the page that a client came or went.
pub(crate) fn clients_changed(shared: &Shared) {
    if shared.http_addr.is_some() {
        publish(shared, json!({ "type": "clients", "clients": clients_json(shared) }), false);
    }
}

fn report_json(latest: &LatestReport, overlay: bool) -> serde_json::Value {
    let report = &latest.computed.report;
    let targets: Vec<_> = report
        .targets
        .iter()
        .map(|t| {
            json!({
                "kind": t.kind, "id": t.id, "state": t.state, "actionable": t.actionable,
                "score": t.score, "reason": t.reason, "polygon_px": t.polygon_px, "centre_px": t.centre_px,
            })
        })
        .collect();
    json!({
        "type": "report",
        "serial": latest.serial,
        "task": report.task,
        "frame_index": latest.entry.frame.index,
        "width": latest.entry.frame.color.width(),
        "height": latest.entry.frame.color.height(),
        "recognition_ms": latest.computed.recognition_ms,
        "timings_ms": report.timings_ms,
        "targets": targets,
        "overlay": overlay,
    })
}

/// Whether a pose asked for now would be given: `ok`, and when not the refusal's `code` and
/// `cause`.
fn health_json(shared: &Shared) -> serde_json::Value {
    match shared.engine.staleness() {
        None => json!({ "ok": true, "code": null, "cause": null }),
        Some((code, cause)) => json!({ "ok": false, "code": code, "cause": cause }),
    }
}

/// Forwards every new report to the page, and the health whenever its verdict or code changes.
pub(crate) async fn forward_reports(shared: Arc<Shared>) -> Result<(), crate::ServerError> {
    let mut reports = shared.engine.subscribe_latest();
    let mut shutdown = shared.shutdown.clone();
    let mut health_check = tokio::time::interval(HEALTH_CHECK);
    let mut shown_health = None;
    loop {
        tokio::select! {
            _ = shutdown.wait_for(|&stop| stop) => return Ok(()),
            _ = health_check.tick() => {
                let health = health_json(&shared);
                let verdict = Some((health["ok"].clone(), health["code"].clone()));
                if verdict != shown_health {
                    shown_health = verdict;
                    publish(&shared, json!({ "type": "health", "health": health }), false);
                }
                continue;
            }
            changed = reports.changed() => if changed.is_err() { return Ok(()) },
        }
        let latest = reports.borrow_and_update().clone();
        if let Some(latest) = latest {
            publish(&shared, report_json(&latest, shared.annotate.is_none()), false);
        }
    }
}

/// A drawn and encoded picture, or why it could not be made.
type Picture = Result<Bytes, String>;

struct Dash {
    shared: Arc<Shared>,
    /// The newest picture asked for: its key, and its JPEG once made (every request for that
    /// key waits for the one drawing).
    picture: Mutex<Option<(String, Arc<OnceCell<Picture>>)>>,
    /// One permit per open event stream.
    event_streams: Arc<Semaphore>,
    /// Required as `?token=` when the dashboard is not on loopback and a token is set.
    token: Option<String>,
    /// The address it listens on: requests must name it as their `Host`.
    addr: Option<SocketAddr>,
}

/// Serves the dashboard on `listener` until shutdown: at most `max_http_connections` at once,
/// each closed when a request's headers take over `http_header_timeout`.
pub(crate) async fn serve(listener: tokio::net::TcpListener, shared: Arc<Shared>) -> Result<(), crate::ServerError> {
    let config = &shared.config;
    let token = config.token.clone().filter(|_| !config.http_bind.is_loopback());
    let addr = listener.local_addr().ok();
    let event_streams = Arc::new(Semaphore::new(config.max_event_streams));
    let dash = Arc::new(Dash { shared: shared.clone(), picture: Mutex::new(None), event_streams, token, addr });
    let app = Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/api/state", get(state))
        .route("/events", get(events))
        .route("/frame.jpg", get(picture))
        .layer(middleware::from_fn_with_state(dash.clone(), guard))
        .with_state(dash);
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(config.http_header_timeout);
    let slots = Arc::new(Semaphore::new(config.max_http_connections));
    crate::tcp::accept_until_shutdown(listener, &shared, |stream, _, connections| {
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            // A full socket buffer on a fresh connection is not worth waiting for.
            let _ = stream.try_write(FULL);
            return;
        };
        let connection = http.serve_connection(TokioIo::new(stream), TowerToHyperService::new(app.clone()));
        let mut stop = shared.shutdown.clone();
        connections.spawn(async move {
            let _slot = slot;
            let mut connection = std::pin::pin!(connection);
            tokio::select! {
                _ = connection.as_mut() => return,
                _ = stop.wait_for(|&stop| stop) => {}
            }
            // Finishes the request in progress, if any, then closes.
            connection.as_mut().graceful_shutdown();
            let _ = connection.await;
        });
    })
    .await;
    Ok(())
}

/// True when `host`, a request's `Host` header, names the address the dashboard listens on:
/// that IP literal (any of this machine's when it listens on all of them) or, on loopback,
/// `localhost`, with its port. A page served under any other name (a DNS-rebinding site in a
/// browser on the cell PC) gets nothing.
fn host_allowed(host: &str, bound: SocketAddr) -> bool {
    let any = bound.ip().is_unspecified();
    match host.parse::<SocketAddr>() {
        Ok(named) => named.port() == bound.port() && (any || named.ip() == bound.ip()),
        Err(_) => host == format!("localhost:{}", bound.port()) && (any || bound.ip().is_loopback()),
    }
}

async fn guard(State(dash): State<Arc<Dash>>, request: Request, next: Next) -> Response {
    let host = request.headers().get(header::HOST).and_then(|h| h.to_str().ok());
    if let Some(bound) = dash.addr
        && !host.is_some_and(|h| host_allowed(h, bound))
    {
        let message = format!("this dashboard answers only as http://{bound}/\n");
        return (StatusCode::MISDIRECTED_REQUEST, message).into_response();
    }
    if let Some(token) = &dash.token {
        let wanted = format!("token={token}");
        if !request.uri().query().is_some_and(|q| q.split('&').any(|pair| pair == wanted)) {
            return (StatusCode::UNAUTHORIZED, "open the dashboard as /?token=TOKEN\n").into_response();
        }
    }
    next.run(request).await
}

/// The audit log's records: written, known to be on the disk, failed.
fn audit_json(counts: &AuditCounts) -> serde_json::Value {
    let load = |count: &AtomicU64| count.load(Ordering::Relaxed);
    json!({ "written": load(&counts.written), "synced": load(&counts.synced), "errors": load(&counts.errors) })
}

async fn state(State(dash): State<Arc<Dash>>) -> Response {
    let shared = &dash.shared;
    let history: Vec<serde_json::Value> = shared
        .history
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .iter()
        .filter_map(|text| serde_json::from_str(text).ok())
        .collect();
    let latest = shared.engine.subscribe_latest().borrow().clone();
    let body = json!({
        "tcp_addr": shared.tcp_addr.to_string(),
        "http_addr": shared.http_addr.map(|a| a.to_string()),
        "task": shared.engine.task_name(),
        "source": shared.source_name,
        "auth": shared.config.token.is_some(),
        "clients": clients_json(shared),
        "history": history,
        "report": latest.map(|l| report_json(&l, shared.annotate.is_none())),
        "frame_index": shared.engine.latest_frame().map(|e| e.frame.index),
        "health": health_json(shared),
        "audit": audit_json(&shared.audit.counts),
    });
    axum::Json(body).into_response()
}

enum Step {
    Stop,
    Send(Arc<str>),
    Skip,
}

async fn events(State(dash): State<Arc<Dash>>) -> Response {
    let Ok(permit) = dash.event_streams.clone().try_acquire_owned() else {
        let message = format!("{} event streams are open already\n", dash.shared.config.max_event_streams);
        return (StatusCode::SERVICE_UNAVAILABLE, message).into_response();
    };
    event_stream(dash.shared.events.subscribe(), dash.shared.shutdown.clone(), permit).into_response()
}

/// The dashboard events until shutdown; `permit` is held as long as the stream is open.
fn event_stream(
    receiver: tokio::sync::broadcast::Receiver<Arc<str>>,
    shutdown: tokio::sync::watch::Receiver<bool>,
    permit: OwnedSemaphorePermit,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let state = (receiver, shutdown, permit);
    let stream = futures_util::stream::unfold(state, |(mut receiver, mut shutdown, permit)| async move {
        loop {
            let next = tokio::select! {
                _ = shutdown.wait_for(|&stop| stop) => Step::Stop,
                message = receiver.recv() => match message {
                    Ok(text) => Step::Send(text),
                    Err(RecvError::Lagged(_)) => Step::Skip,
                    Err(RecvError::Closed) => Step::Stop,
                },
            };
            match next {
                Step::Stop => return None,
                Step::Skip => continue,
                Step::Send(text) => return Some((Ok(Event::default().data(&*text)), (receiver, shutdown, permit))),
            }
        }
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}

async fn picture(State(dash): State<Arc<Dash>>) -> Response {
    let shared = &dash.shared;
    let latest = shared.engine.subscribe_latest().borrow().clone();
    let frame = shared.engine.latest_frame();
    let (key, job): (String, Box<dyn FnOnce() -> image::RgbImage + Send>) = match (latest, &shared.annotate) {
        (Some(latest), Some(annotate)) => {
            let annotate = annotate.clone();
            (format!("r{}", latest.serial), Box::new(move || annotate(&latest.entry.frame, &latest.computed.report)))
        }
        (Some(latest), None) => {
            (format!("f{}", latest.entry.generation), Box::new(move || latest.entry.frame.color.clone()))
        }
        (None, _) => match frame {
            Some(entry) => (format!("f{}", entry.generation), plain(entry)),
            None => return (StatusCode::NOT_FOUND, "no frame yet\n").into_response(),
        },
    };
    let cell = {
        let mut newest = dash.picture.lock().unwrap_or_else(PoisonError::into_inner);
        match &*newest {
            Some((newest_key, cell)) if *newest_key == key => cell.clone(),
            _ => {
                let cell = Arc::new(OnceCell::new());
                *newest = Some((key, cell.clone()));
                cell
            }
        }
    };
    let made = cell.get_or_init(|| encode(job)).await.clone();
    match made {
        Ok(bytes) => {
            ([(header::CONTENT_TYPE, "image/jpeg"), (header::CACHE_CONTROL, "no-store")], bytes).into_response()
        }
        Err(message) => (StatusCode::INTERNAL_SERVER_ERROR, format!("{message}\n")).into_response(),
    }
}

/// Draws the picture with `job` and encodes it as a JPEG, on a blocking thread.
async fn encode(job: Box<dyn FnOnce() -> image::RgbImage + Send>) -> Picture {
    let encoded = tokio::task::spawn_blocking(move || {
        let image = job();
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 85).encode_image(&image).map(|()| bytes)
    })
    .await;
    match encoded {
        Ok(Ok(bytes)) => Ok(Bytes::from(bytes)),
        Ok(Err(e)) => Err(format!("encoding: {e}")),
        Err(_) => Err("drawing the picture failed".to_string()),
    }
}

fn plain(entry: Arc<FrameEntry>) -> Box<dyn FnOnce() -> image::RgbImage + Send> {
    Box::new(move || entry.frame.color.clone())
}

//! Load generator for `sightline bench serve`: N clients on their own connections, each
//! sending its requests one after the other, bounded in count and in time.

use serde::Serialize;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

/// What a load run measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchResult {
    /// Clients that ran.
    pub clients: usize,
    /// Replies received and matched.
    pub requests: usize,
    /// Failed requests: `ERR` replies, wrong sequence numbers, connection failures, and
    /// requests not sent because the deadline passed.
    pub errors: usize,
    /// Wall time of the run, seconds.
    pub elapsed_s: f64,
    /// Replies per second.
    pub throughput: f64,
    /// Median request latency, ms.
    pub p50_ms: f64,
    /// 99th percentile latency, ms.
    pub p99_ms: f64,
    /// Worst latency, ms.
    pub max_ms: f64,
    /// The first error seen, for the report.
    pub first_error: Option<String>,
}

/// Runs `clients` connections to `addr`, each sending `request` (a text command without
/// sequence number, e.g. `LOCATE labware 1`) `requests_per_client` times with sequence numbers
/// and checking each reply's number and `OK`. Stops sending at `deadline` after the start.
pub async fn bench_clients(
    addr: SocketAddr,
    clients: usize,
    requests_per_client: usize,
    deadline: Duration,
    request: &str,
) -> BenchResult {
    let started = Instant::now();
    let end = tokio::time::Instant::now() + deadline;
    let mut tasks = tokio::task::JoinSet::new();
    for client in 0..clients {
        let request = request.to_string();
        tasks.spawn(async move {
            match tokio::time::timeout_at(end, one_client(addr, client, requests_per_client, &request, end)).await {
                Ok(result) => result,
                Err(_) => ClientRun {
                    latencies_ms: Vec::new(),
                    errors: requests_per_client,
                    first_error: Some("deadline".into()),
                },
            }
        });
    }
    let mut latencies = Vec::with_capacity(clients * requests_per_client);
    let mut errors = 0;
    let mut first_error = None;
    while let Some(joined) = tasks.join_next().await {
        match joined {
            Ok(run) => {
                errors += run.errors;
                latencies.extend(run.latencies_ms);
                if first_error.is_none() {
                    first_error = run.first_error;
                }
            }
            Err(e) => {
                errors += requests_per_client;
                first_error.get_or_insert_with(|| format!("client task: {e}"));
            }
        }
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    latencies.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        if latencies.is_empty() {
            return f64::NAN;
        }
        let rank = ((q * latencies.len() as f64).ceil() as usize).clamp(1, latencies.len());
        latencies[rank - 1]
    };
    BenchResult {
        clients,
        requests: latencies.len(),
        errors,
        elapsed_s,
        throughput: latencies.len() as f64 / elapsed_s.max(1e-9),
        p50_ms: quantile(0.50),
        p99_ms: quantile(0.99),
        max_ms: latencies.last().copied().unwrap_or(f64::NAN),
        first_error,
    }
}

struct ClientRun {
    latencies_ms: Vec<f64>,
    errors: usize,
    first_error: Option<String>,
}

async fn one_client(
    addr: SocketAddr,
    client: usize,
    count: usize,
    request: &str,
    end: tokio::time::Instant,
) -> ClientRun {
    let mut run = ClientRun { latencies_ms: Vec::with_capacity(count), errors: 0, first_error: None };
    let fail = |run: &mut ClientRun, n: usize, why: String| {
        run.errors += n;
        run.first_error.get_or_insert(why);
    };
    let stream = match TcpStream::connect(addr).await {
        Ok(stream) => stream,
        Err(e) => {
            fail(&mut run, count, format!("connect {addr}: {e}"));
            return run;
        }
    };
    let _ = stream.set_nodelay(true);
    let (read, mut write) = stream.into_split();
    let mut replies = BufReader::new(read);
    let mut reply = String::new();
    for i in 0..count {
        if tokio::time::Instant::now() >= end {
            fail(&mut run, count - i, "deadline".into());
            break;
        }
        // Sequence numbers unique across clients, so a misrouted reply is caught.
        let seq = (client * count + i) as u32;
        let line = format!("{seq} {request}\n");
        let sent = Instant::now();
        if let Err(e) = write.write_all(line.as_bytes()).await {
            fail(&mut run, count - i, format!("send: {e}"));
            break;
        }
        reply.clear();
        match replies.read_line(&mut reply).await {
            Ok(0) | Err(_) => {
                fail(&mut run, count - i, "connection closed".into());
                break;
            }
            Ok(_) => {}
        }
        let latency = sent.elapsed().as_secs_f64() * 1000.0;
        let expected = format!("{seq} OK ");
        if reply.starts_with(&expected) {
            run.latencies_ms.push(latency);
        } else {
            fail(&mut run, 1, format!("request {seq}: reply {:?}", reply.trim_end()));
        }
    }
    run
}

//! `sightline serve --app labware|sheet`: the robot-facing service — TCP line protocol (and
//! JSON lines), audit log and live dashboard — answering from one application on a simulated,
//! replayed or watched frame source. `docs/PROTOCOL.md` is the protocol reference.

use crate::commands::labware::{load_catalog, load_config};
use anyhow::{Context, Result, bail};
use sightline_scene::{DirectoryWatch, FrameSource, SceneReplay};
use sightline_server::{AnnotateFn, Server, ServerConfig};
use sightline_sim::{CellKind, SimulatedCell};
use sightline_tasks::Locator;
use sightline_tasks::labware::LabwareLocator;
use sightline_tasks::sheet::{Layout, SheetLocator, annotate_report};
use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// The applications the service can answer from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum App {
    /// Labware and holder marks (seed 000): `GRASP` = labware, `PLACE` = holder.
    Labware,
    /// Laser-cut parts on a sheet (seed 003): `GRASP` = part.
    Sheet,
}

impl App {
    /// The simulated cell that plays this application's scene.
    fn cell(self) -> CellKind {
        match self {
            Self::Labware => CellKind::Labware,
            Self::Sheet => CellKind::Sheet,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The application that answers.
    #[arg(long, value_enum, default_value_t = App::Labware)]
    app: App,
    /// Live simulator as the frame source (the default): the application's own cell unless
    /// named.
    #[arg(long, conflicts_with_all = ["scene", "watch"])]
    sim: Option<String>,
    /// Replay a scene folder (looping).
    #[arg(long, conflicts_with = "watch")]
    scene: Option<PathBuf>,
    /// Watch a scene folder for new frames.
    #[arg(long)]
    watch: Option<PathBuf>,
    /// Address of the TCP protocol and the dashboard (loopback unless you say otherwise;
    /// anything else needs --token).
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// TCP port of the line protocol.
    #[arg(long, default_value_t = sightline_server::DEFAULT_PORT)]
    port: u16,
    /// Port of the web dashboard (0 = none).
    #[arg(long, default_value_t = sightline_server::DEFAULT_HTTP_PORT)]
    http_port: u16,
    /// Append every request and reply to this JSON-lines file.
    #[arg(long)]
    audit: Option<PathBuf>,
    /// Shared token, at least 16 characters: clients send `AUTH <token>` first.
    #[arg(long)]
    token: Option<String>,
    /// Line-protocol connections at most (256 when omitted); a newer one takes the slot of the
    /// oldest that has made no request (not authenticated, with --token).
    #[arg(long)]
    max_clients: Option<usize>,
    /// Line-protocol connections from one address at most (128 when omitted), same rule.
    #[arg(long)]
    max_clients_per_peer: Option<usize>,
    /// Dashboard connections at most (64 when omitted).
    #[arg(long)]
    max_http_connections: Option<usize>,
    /// Time a dashboard request has to send its headers, milliseconds (10000 when omitted).
    #[arg(long)]
    http_header_timeout_ms: Option<u64>,
    /// Dashboard event streams open at once at most (16 when omitted).
    #[arg(long)]
    max_event_streams: Option<usize>,
    /// Seconds between frames of the source.
    #[arg(long, default_value_t = 1.0)]
    period_s: f64,
    /// Oldest frame a pose may come from while the source is live, milliseconds (older:
    /// `ERR STALE_FRAME`); three periods plus one second when omitted.
    #[arg(long)]
    max_frame_age_ms: Option<u64>,
    /// Catalog folder (labware); the project's own marks when omitted.
    #[arg(long)]
    catalog: Option<PathBuf>,
    /// The application's config (TOML): `LabwareConfig` or `SheetConfig`; defaults otherwise.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The sheet's part layout (CSV, JSON or DXF); defaults to `layout.csv` in the scene or
    /// watched folder, or the simulated sheet's own.
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Simulator seed (with --sim).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulator knobs (with --sim), e.g. `--set lighting=N_L`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Also serve over Zenoh: the queryable `sightline/<cell>/locate` and the publisher
    /// `sightline/<cell>/detections`.
    #[cfg(feature = "zenoh")]
    #[arg(long)]
    zenoh: bool,
    /// The cell name in the Zenoh keys.
    #[cfg(feature = "zenoh")]
    #[arg(long, default_value = "default", requires = "zenoh")]
    zenoh_cell: String,
    /// Zenoh endpoint to connect to (a router or peer), e.g. `tcp/192.168.1.5:7447`; repeatable.
    #[cfg(feature = "zenoh")]
    #[arg(long, value_name = "ENDPOINT", requires = "zenoh")]
    zenoh_connect: Vec<String>,
    /// Zenoh endpoint to listen on (default `tcp/127.0.0.1:7447`; loopback only); repeatable.
    #[cfg(feature = "zenoh")]
    #[arg(long, value_name = "ENDPOINT", requires = "zenoh")]
    zenoh_listen: Vec<String>,
    /// Find Zenoh peers by UDP multicast scouting (off by default).
    #[cfg(feature = "zenoh")]
    #[arg(long, requires = "zenoh")]
    zenoh_scout: bool,
}

/// The Zenoh settings the arguments name, if `--zenoh`.
#[cfg(feature = "zenoh")]
fn zenoh_config(args: &Args) -> Option<sightline_server::ZenohConfig> {
    let default = sightline_server::ZenohConfig::default();
    args.zenoh.then(|| sightline_server::ZenohConfig {
        cell: args.zenoh_cell.clone(),
        connect: args.zenoh_connect.clone(),
        listen: if args.zenoh_listen.is_empty() { default.listen.clone() } else { args.zenoh_listen.clone() },
        multicast_scouting: args.zenoh_scout,
    })
}

/// The frame source the arguments name.
fn source(args: &Args) -> Result<Box<dyn FrameSource>> {
    if !(args.period_s.is_finite() && args.period_s > 0.0) {
        bail!("--period-s {} must be a positive number of seconds", args.period_s);
    }
    let period = Duration::from_secs_f64(args.period_s);
    if let Some(dir) = &args.scene {
        return Ok(Box::new(SceneReplay::open(dir, true, period).map_err(|e| anyhow::anyhow!("{e}"))?));
    }
    if let Some(dir) = &args.watch {
        return Ok(Box::new(DirectoryWatch::new(dir, period)));
    }
    let (cell, overrides) = simulated(args)?;
    Ok(Box::new(SimulatedCell::new(cell, args.seed, overrides, period)?))
}

/// The simulated cell and its knobs, when the source is the simulator.
fn simulated(args: &Args) -> Result<(CellKind, Vec<(String, String)>)> {
    let cell = match &args.sim {
        Some(name) => crate::commands::sim::parse_cell(name)?,
        None => args.app.cell(),
    };
    if cell != args.app.cell() {
        bail!("--sim {cell}: the {:?} application answers on the {} cell", args.app, args.app.cell());
    }
    Ok((cell, crate::commands::sim::parse_overrides(&args.overrides)?))
}

/// The sheet's layout: `--layout`, the folder's `layout.csv`, or the simulated sheet's.
fn sheet_layout(args: &Args) -> Result<Layout> {
    if let Some(path) = &args.layout {
        return Ok(Layout::load(path)?);
    }
    if let Some(dir) = args.scene.as_ref().or(args.watch.as_ref()) {
        let path = dir.join("layout.csv");
        return Layout::load(&path).with_context(|| format!("{}: give the layout with --layout", dir.display()));
    }
    let (_, overrides) = simulated(args)?;
    let csv = sightline_sim::SheetConfig::from_overrides(&overrides).and_then(|c| c.layout_csv())?;
    Ok(Layout::from_csv_str(&csv, "the simulated sheet's layout.csv")?)
}

/// The application the arguments name, and how the dashboard draws its reports.
fn application(args: &Args) -> Result<(Arc<dyn Locator>, AnnotateFn)> {
    Ok(match args.app {
        App::Labware => {
            let config = load_config(args.config.as_deref())?;
            let catalog = load_catalog(args.catalog.as_deref(), &config)?;
            (Arc::new(LabwareLocator::new(catalog, config)?), Arc::new(sightline_tasks::labware::annotate))
        }
        App::Sheet => {
            let config = crate::commands::read_toml(args.config.as_deref())?;
            (Arc::new(SheetLocator::new(sheet_layout(args)?, config)?), Arc::new(annotate_report))
        }
    })
}

pub fn run(args: Args) -> Result<()> {
    // A service must not die when its standard output goes away (`main` restores SIGPIPE's
    // default for the pipeline commands): writes to a closed pipe then fail, and are ignored.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to ignore, before the runtime's threads start.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
    let (locator, annotate_fn) = application(&args)?;
    let grasp = locator.roles().grasp.unwrap_or_else(|| "KIND".to_string());
    let app = locator.name().to_string();
    let source = source(&args)?;
    let defaults = ServerConfig::default();
    let server_config = ServerConfig {
        bind: args.bind,
        port: args.port,
        http_bind: args.bind,
        http_port: (args.http_port != 0).then_some(args.http_port),
        audit: args.audit.clone(),
        token: args.token.clone(),
        max_frame_age: args.max_frame_age_ms.map(Duration::from_millis),
        max_clients: args.max_clients.unwrap_or(defaults.max_clients),
        max_clients_per_peer: args.max_clients_per_peer.unwrap_or(defaults.max_clients_per_peer),
        max_http_connections: args.max_http_connections.unwrap_or(defaults.max_http_connections),
        http_header_timeout: args.http_header_timeout_ms.map_or(defaults.http_header_timeout, Duration::from_millis),
        max_event_streams: args.max_event_streams.unwrap_or(defaults.max_event_streams),
        #[cfg(feature = "zenoh")]
        zenoh: zenoh_config(&args),
        ..defaults
    };
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    runtime.block_on(async move {
        let server = Server::start(server_config, source, locator, Some(annotate_fn)).await?;
        let stop = stop_signal();
        use std::fmt::Write as _;
        let mut banner =
            format!("sightline serve: the {app} application, TCP line protocol on {}\n", server.tcp_addr());
        if let Some(http) = server.http_addr() {
            let _ = writeln!(banner, "dashboard: http://{http}/");
        }
        #[cfg(feature = "zenoh")]
        if let Some(zenoh) = zenoh_config(&args) {
            let _ = writeln!(
                banner,
                "zenoh: listening on {}, queryable {} (e.g. {}?kind={};id=1), detections on {}",
                zenoh.listen.join(", "),
                zenoh.locate_key(),
                zenoh.locate_key(),
                grasp,
                zenoh.detections_key()
            );
        }
        let _ = writeln!(
            banner,
            "try: printf '1 PING\\n2 LOCATE {} 1\\n' | nc {} {}",
            grasp,
            server.tcp_addr().ip(),
            server.tcp_addr().port()
        );
        // The service outlives whoever reads its standard output: a closed pipe loses the banner,
        // never the service.
        let mut stdout = std::io::stdout();
        let _ =
            std::io::Write::write_all(&mut stdout, banner.as_bytes()).and_then(|()| std::io::Write::flush(&mut stdout));
        server.run_until(stop).await?;
        anyhow::Ok(())
    })
}

/// Resolves on Ctrl-C, or on SIGTERM (a service manager stopping the service): either ends the
/// service the same way, its `stop` and `disconnect` records written. The SIGTERM handler is in
/// place when this returns (call it before announcing the service), not only once polled.
fn stop_signal() -> impl std::future::Future<Output = ()> {
    #[cfg(unix)]
    let term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    async move {
        #[cfg(unix)]
        if let Some(mut term) = term {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
            return;
        }
        let _ = tokio::signal::ctrl_c().await;
    }
}

//! The contract seen from the service: a stateful application gets its window of frames and
//! keeps its state across them, and the sheet application (seed 003) is served over TCP like
//! the labware marks, with `GRASP` standing for its parts.

use crate::common::*;
use sightline_contract::{
    CellState, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError, WindowSpec,
};
use sightline_eval::sheet::{SheetScenario, SheetShot, sim_shot};
use sightline_scene::{FnSource, FrameSource};
use sightline_server::Server;
use sightline_tasks::sheet::{PartState, SheetConfig, SheetLocator};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

/// Wants 2 frames, uses up to 3; its state is the frame indices it has seen. Each answer's
/// reason lists the window's frame indices and how many frames the state has seen.
struct Windowed;

impl Locator for Windowed {
    fn name(&self) -> &str {
        "windowed"
    }

    fn roles(&self) -> Roles {
        Roles::new(Some("item"), None)
    }

    fn window(&self) -> WindowSpec {
        WindowSpec::new(2, 3)
    }

    fn new_state(&self) -> CellState {
        CellState::new(Vec::<usize>::new())
    }

    fn locate(
        &self,
        window: &FrameWindow<'_>,
        state: &mut CellState,
        query: &TargetQuery,
    ) -> Result<Report, TaskError> {
        let seen = state.get_mut::<Vec<usize>>(self.name())?;
        let newest = window.newest().index;
        if !seen.contains(&newest) {
            seen.push(newest);
        }
        let indices: Vec<String> = window.frames().iter().map(|f| f.index.to_string()).collect();
        let id = match query {
            TargetQuery::One { id, .. } => *id,
            _ => 1,
        };
        let target = TargetReport {
            id,
            kind: "item".into(),
            state: "found".into(),
            actionable: true,
            reason: format!("window={} seen={}", indices.join(","), seen.len()),
            score: 1.0,
            polygon_px: Vec::new(),
            centre_px: None,
            pose: None,
            approach_pose: None,
            details: BTreeMap::new(),
        };
        Ok(Report { task: "windowed".into(), frame_index: newest, targets: vec![target], timings_ms: Vec::new() })
    }
}

/// The numbers after `key=` in a reply.
fn field(reply: &str, key: &str) -> String {
    let start = reply.find(&format!("{key}=")).unwrap_or_else(|| panic!("no {key}= in {reply}")) + key.len() + 1;
    reply[start..].split(|c: char| c.is_whitespace() || c == '"').next().unwrap_or("").to_string()
}

#[tokio::test]
async fn a_stateful_application_gets_its_window_and_keeps_its_state() {
    let server = Server::start(config(), stream_source(Duration::from_millis(15)), Arc::new(Windowed), None)
        .await
        .expect("server starts on loopback");
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let mut last_seen = 0;
    for seq in 0..6 {
        let reply = client.ask(&format!("{seq} GRASP 4 NEXT")).await;
        assert!(reply.contains("OK GRASP item 4 found"), "{reply}");
        let window: Vec<usize> = field(&reply, "window").split(',').map(|i| i.parse().expect("an index")).collect();
        assert!(!window.is_empty() && window.len() <= 3, "{reply}");
        assert!(window.windows(2).all(|w| w[1] == w[0] + 1), "consecutive frames, oldest first: {reply}");
        let seen: usize = field(&reply, "seen").parse().expect("a count");
        assert!(seen > last_seen, "the state grows with new frames: {reply}");
        last_seen = seen;
    }
    assert!(last_seen >= 6, "six new frames were seen: {last_seen}");
    let reply = client.ask("9 PLACE 1").await;
    assert!(reply.starts_with("9 ERR UNKNOWN_TARGET") && reply.contains("windowed"), "{reply}");
    server.shutdown().await.expect("clean shutdown");
}

/// A 3 × 1 sheet: part 1 aligned, part 2 tilted 20°, part 3 absent, seen from 1.2 m.
pub fn sheet_shot() -> SheetShot {
    use PartState::*;
    let scenario = SheetScenario {
        name: "served".into(),
        seed: 11,
        sheet_size_m: [0.66, 0.22],
        grid: [3, 1],
        distance_m: 1.2,
        elevation_deg: 60.0,
        azimuth_deg: 10.0,
        states: vec![Aligned, Tilted, Absent],
        tilts_deg: vec![0.0, 20.0, 0.0],
        tilt_axis_deg: 30.0,
    };
    sim_shot(&scenario, 0, 3).expect("simulated sheet")
}

/// The sheet's frames played in a loop, numbered on.
pub fn sheet_source(shot: &SheetShot) -> Box<dyn FrameSource> {
    let frames = shot.frames.clone();
    Box::new(FnSource::new("simulated sheet", Duration::from_millis(20), move |i| {
        let mut frame = frames[i % frames.len()].clone();
        frame.index = i;
        Ok(frame)
    }))
}

pub fn sheet_locator(shot: &SheetShot) -> Arc<SheetLocator> {
    Arc::new(SheetLocator::new(shot.layout.clone(), SheetConfig::default()).expect("sheet locator"))
}

#[tokio::test]
async fn the_sheet_is_served_over_tcp_with_grasp_for_its_parts() {
    let shot = sheet_shot();
    let server = Server::start(config(), sheet_source(&shot), sheet_locator(&shot), None)
        .await
        .expect("server starts on loopback");
    let mut client = Client::connect(server.tcp_addr()).await;
    wait_for_frame(&mut client).await;
    let reply = client.ask("1 LOCATE part 1").await;
    assert!(reply.starts_with("1 OK LOCATE part 1 aligned"), "{reply}");
    let reply = client.ask("2 GRASP 2").await;
    assert!(reply.starts_with("2 OK GRASP part 2 tilted"), "{reply}");
    let reply = client.ask("3 GRASP 3").await;
    assert!(reply.starts_with("3 ERR NOT_ACTIONABLE part 3"), "{reply}");
    let reply = client.ask("4 PLACE 1").await;
    assert!(reply.starts_with("4 ERR UNKNOWN_TARGET") && reply.contains("sheet"), "{reply}");
    let reply = client.ask("5 LOCATE labware 1").await;
    assert!(reply.starts_with("5 ERR UNKNOWN_TARGET"), "{reply}");
    let reply = client.ask("6 LOCATE part 99").await;
    assert!(reply.starts_with("6 ERR UNKNOWN_TARGET") && reply.contains("99"), "{reply}");
    server.shutdown().await.expect("clean shutdown");
}

//! Issue #23, item 3: a layout shifted 50 mm changed verdicts without a warning. The layout is
//! now checked against the cut-outs seen open (`sheet::holes`). Oracle: the simulator's sheet
//! with its own layout (no error, the note says it was checked) and the same layout moved by a
//! known offset (an error stating that offset within 3 mm, no report at all); with every part in
//! place there is nothing to check, and the note says so.

use sightline_sim::{CellKind, render_cell};
use sightline_tasks::sheet::{Layout, SheetConfig, analyze_sheet};
use sightline_tasks::{Frame, FrameWindow};

/// The simulator's default 4 × 3 sheet with `states`, its 3 frames and its layout.
fn sheet(states: &str) -> (Vec<Frame>, Layout) {
    let overrides = vec![("states".to_string(), states.to_string())];
    let frames: Vec<Frame> =
        (0..3).map(|index| render_cell(CellKind::Sheet, 7, index, &overrides).expect("render").0).collect();
    let config = sightline_sim::SheetConfig::from_overrides(&overrides).expect("knobs");
    let layout = Layout::from_csv_str(&config.layout_csv().expect("csv"), "layout.csv").expect("layout");
    (frames, layout)
}

fn shifted(layout: &Layout, dx: f64, dy: f64) -> Layout {
    let mut layout = layout.clone();
    for part in &mut layout.parts {
        part.x_m += dx;
        part.y_m += dy;
    }
    layout
}

#[test]
fn a_shifted_layout_is_an_error_stating_the_offset() {
    let (frames, layout) =
        sheet("aligned,absent,aligned,fallen,tilted,aligned,absent,aligned,aligned,fallen,aligned,tilted");
    let window = FrameWindow::from_slice(&frames).unwrap();
    let config = SheetConfig::default();
    let right = analyze_sheet(&window, &layout, &config).expect("the right layout passes");
    assert_eq!(right.notes.len(), 1);
    assert!(right.notes[0].starts_with("layout checked against the cut-outs"), "{}", right.notes[0]);
    assert!(right.parts.iter().any(|p| p.pickable), "{}", right.to_table());
    eprintln!("{}", right.notes[0]);

    // The layout 50 mm off along +x: the cut-outs lie at −50 mm from it.
    for (dx, dy) in [(0.05, 0.0), (-0.02, 0.035)] {
        let err = analyze_sheet(&window, &shifted(&layout, dx, dy), &config).expect_err("shifted").to_string();
        eprintln!("{err}");
        let number = |key: &str| -> f64 {
            let rest = &err[err.find(key).unwrap_or_else(|| panic!("{key} in {err}")) + key.len()..];
            rest.split_whitespace().next().unwrap().parse().unwrap()
        };
        assert!(err.contains("layout") && err.contains("mm off the measured cut-outs"), "{err}");
        assert!((number("dx ") + 1000.0 * dx).abs() < 3.0 && (number("dy ") + 1000.0 * dy).abs() < 3.0, "{err}");
    }
}

#[test]
fn with_every_part_in_place_the_note_says_the_check_cannot_judge() {
    let (frames, layout) = sheet(&["aligned"; 12].join(","));
    let window = FrameWindow::from_slice(&frames).unwrap();
    let report = analyze_sheet(&window, &shifted(&layout, 0.05, 0.0), &SheetConfig::default()).expect("no error");
    assert!(report.notes[0].starts_with("layout not checked against the cut-outs"), "{}", report.notes[0]);
}

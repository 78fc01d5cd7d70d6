//! Layout readers: CSV and JSON, and their errors naming the input (DXF: `sheet_layout_dxf.rs`).

use sightline_tasks::sheet::{Layout, PartShape};

#[test]
fn csv_with_any_column_order_and_extra_columns() {
    let text =
        "shape,id,y_m,x_m,height_m,width_m,note\nrectangle,1,0.2,0.1,0.05,0.08,a\ncircle,2,-0.3,0.4,0.06,0.06,\n";
    let layout = Layout::from_csv_str(text, "parts.csv").unwrap();
    assert_eq!(layout.parts.len(), 2);
    assert_eq!(layout.parts[0].x_m, 0.1);
    assert_eq!(layout.parts[0].width_m, 0.08);
    assert_eq!(layout.parts[1].shape, PartShape::Circle);
}

#[test]
fn csv_row_with_a_missing_field_names_file_row_and_field() {
    let text = "id,x_m,y_m,shape,width_m,height_m\n1,0.1,0.2,rectangle,0.05,0.05\n2,0.3,,rectangle,0.05,0.05\n";
    let err = Layout::from_csv_str(text, "parts.csv").unwrap_err().to_string();
    assert!(err.contains("parts.csv") && err.contains("row 3") && err.contains("y_m"), "{err}");
    let short = "id,x_m,y_m,shape,width_m,height_m\n1,0.1,0.2,rectangle,0.05\n";
    let err = Layout::from_csv_str(short, "parts.csv").unwrap_err().to_string();
    assert!(err.contains("row 2") && err.contains("height_m"), "{err}");
    let no_column = "id,x_m,y_m,shape,width_m\n1,0.1,0.2,rectangle,0.05\n";
    let err = Layout::from_csv_str(no_column, "parts.csv").unwrap_err().to_string();
    assert!(err.contains("missing column") && err.contains("height_m"), "{err}");
    let bad_number = "id,x_m,y_m,shape,width_m,height_m\n1,0.1,abc,rectangle,0.05,0.05\n";
    let err = Layout::from_csv_str(bad_number, "parts.csv").unwrap_err().to_string();
    assert!(err.contains("\"abc\""), "{err}");
    let dup = "id,x_m,y_m,shape,width_m,height_m\n1,0,0,rect,0.05,0.05\n1,1,0,rect,0.05,0.05\n";
    assert!(Layout::from_csv_str(dup, "parts.csv").unwrap_err().to_string().contains("twice"));
}

#[test]
fn json_array_or_object() {
    let text = r#"{"parts": [{"id": 3, "x_m": 0.5, "y_m": 0.25, "shape": "rect", "width_m": 0.1, "height_m": 0.2}]}"#;
    let layout = Layout::from_json_str(text, "job.json").unwrap();
    assert_eq!(layout.parts[0].id, 3);
    assert_eq!(layout.parts[0].shape, PartShape::Rectangle);
    let missing = r#"[{"id": 3, "x_m": 0.5, "shape": "circle", "width_m": 0.1, "height_m": 0.1}]"#;
    let err = Layout::from_json_str(missing, "job.json").unwrap_err().to_string();
    assert!(err.contains("job.json") && err.contains("part 1") && err.contains("y_m"), "{err}");
}

#[test]
fn unknown_extension_and_missing_file_are_named() {
    let err = Layout::load("/nonexistent/parts.csv").unwrap_err().to_string();
    assert!(err.contains("/nonexistent/parts.csv"), "{err}");
    let err = Layout::load("job.step").unwrap_err().to_string();
    assert!(err.contains("job.step") && err.contains(".dxf"), "{err}");
}

#[test]
fn json_with_an_unknown_key_is_refused_naming_it() {
    let typo = r#"[{"id": 1, "x_m": 0.1, "y_m": 0.1, "shape": "rect", "width_m": 0.1, "height_m": 0.1, "widht_m": 2}]"#;
    let err = Layout::from_json_str(typo, "job.json").unwrap_err().to_string();
    assert!(err.contains("job.json") && err.contains("widht_m"), "{err}");
    let extra = r#"{"parts": [], "units": "mm"}"#;
    let err = Layout::from_json_str(extra, "job.json").unwrap_err().to_string();
    assert!(err.contains("units"), "{err}");
}

/// Issue #23, item 3: two parts at the same place were both actionable; the error names both.
/// A part nested in an L's notch, or sharing a cut with its neighbour, does not overlap.
#[test]
fn overlapping_parts_are_refused_naming_both() {
    let text = "id,x_m,y_m,shape,width_m,height_m\n4,0.1,0.1,rect,0.05,0.05\n7,0.3,0.1,disc,0.06,0.06\n9,0.1,0.1,rect,0.05,0.05\n";
    let err = Layout::from_csv_str(text, "parts.csv").unwrap_err().to_string();
    assert!(err.contains("parts.csv") && err.contains("parts 4 and 9 overlap"), "{err}");
    let shifted = r#"[{"id": 1, "x_m": 0.1, "y_m": 0.1, "shape": "disc", "width_m": 0.1, "height_m": 0.1},
                      {"id": 2, "x_m": 0.17, "y_m": 0.1, "shape": "rect", "width_m": 0.05, "height_m": 0.05}]"#;
    let err = Layout::from_json_str(shifted, "job.json").unwrap_err().to_string();
    assert!(err.contains("parts 1 and 2 overlap"), "{err}");
    let nested = "id,x_m,y_m,shape,width_m,height_m\n1,0.5,0.5,l,0.2,0.2\n2,0.55,0.55,rect,0.08,0.08\n3,0.65,0.45,rect,0.1,0.1\n";
    assert_eq!(Layout::from_csv_str(nested, "nested.csv").unwrap().parts.len(), 3);
}

/// Issue #23, item 3: a layout wider than any sheet is in the wrong units.
#[test]
fn a_layout_larger_than_any_sheet_is_refused() {
    let mm = "id,x_m,y_m,shape,width_m,height_m\n1,100,100,rect,50,50\n2,2900,1400,rect,50,50\n";
    let err = Layout::from_csv_str(mm, "mm.csv").unwrap_err().to_string();
    assert!(err.contains("mm.csv") && err.contains("metres") && err.contains("10 m"), "{err}");
}

/// The simulator's layouts (its built-in grid, small and large) pass the new checks: no overlap,
/// within a sheet.
#[test]
fn the_simulators_layouts_are_accepted() {
    for (cols, rows) in [(4, 3), (10, 10)] {
        let config = sightline_sim::SheetConfig { grid_cols: cols, grid_rows: rows, ..Default::default() };
        let csv = config.layout_csv().unwrap();
        let layout = Layout::from_csv_str(&csv, "layout.csv").unwrap();
        assert_eq!(layout.parts.len(), (cols * rows) as usize);
    }
}

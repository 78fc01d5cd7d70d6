//! The part layout from the cutting job: where each part lies on the sheet (sheet frame = robot
//! base frame, metres, z up) and how large it is.
//!
//! Three sources, chosen by [`Layout::load`] from the file extension:
//! * CSV with a header, columns `id,x_m,y_m,shape,width_m,height_m` (any order, extra columns
//!   ignored) — the `layout.csv` that `sightline sim` writes (shapes `rect`, `disc`, `l`);
//! * JSON, either an array of parts or `{"parts": [...]}`, each with the same fields;
//! * DXF (the nesting drawing): every closed `LWPOLYLINE`/`POLYLINE`, every `CIRCLE` and every
//!   chain of `LINE`/`ARC` entities whose endpoints meet within `CHAIN_TOLERANCE_M` (10 µm) and close
//!   into a loop is a contour (chained through a hash of the endpoints, `O(n)`). The sheet
//!   outline is skipped: the one contour on a layer whose name holds `SHEET_LAYER_WORDS`
//!   (`sheet`, `stock`), which must then hold every other contour; without such a layer, the
//!   contour that encloses all others when it encloses at least two, or exactly one and is an
//!   axis-aligned rectangle (one contour in a rectangle is the sheet and a part; in any other
//!   shape it is a part and its hole). Contours inside a part are its holes and are skipped. A
//!   part's centre is its contour's area centroid, its size the contour's bounding box, ids are
//!   1, 2, … in file order (polylines and circles, then the chains). Lengths are converted with
//!   the header's `$INSUNITS`, every unit it names (millimetres when unset or 0, as cutting jobs
//!   are); a sheet outline (else a drawing) over [`MAX_SHEET_SIDE_M`] on a side, or a part larger
//!   than the sheet outline, is refused with a hint about `$INSUNITS`. An open polyline is an
//!   error, and so is a `LINE`/`ARC` chain that does not close (the error names its first entity
//!   and the loose end); polyline bulges and `ARC`s are approximated by chords (an arc by chords
//!   of at most `ARC_CHORD_DEG`, 5°); zero-length lines are skipped. DXF needs the crate's `dxf`
//!   feature.
//!
//! Every layout, whatever its source, is refused when its parts span more than
//! [`MAX_SHEET_SIDE_M`] or two parts overlap (by more than [`OVERLAP_TOLERANCE_M`]; the error
//! names both). Every error names the file and, for tables, the row (1-based, counting the
//! header as row 1).

use super::raster::{Grid, bounding_box, cells_at_least, pole_of_inaccessibility};
use crate::TaskError;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[cfg(feature = "dxf")]
mod dxf;
#[cfg(feature = "dxf")]
pub use dxf::{ARC_CHORD_DEG, CHAIN_TOLERANCE_M, SHEET_LAYER_WORDS};

/// Outline kind of a part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartShape {
    /// Axis-aligned rectangle `width_m × height_m` (x × y).
    Rectangle,
    /// Disc of diameter `width_m`.
    Circle,
    /// L: the `width_m × height_m` box with its (+x, +y) quadrant removed down to arms of
    /// [`L_ARM_FRACTION`] of the smaller side (sightline-sim's `l`); `(x_m, y_m)` is the box
    /// centre, which lies in the removed quadrant.
    L,
    /// Any closed contour (from a DXF); `outline_m` holds it.
    Polygon,
}

impl PartShape {
    /// Parses `rectangle`/`rect`/`square`, `circle`/`disc`, `l`/`l_shape`, `polygon`.
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "rectangle" | "rect" | "square" | "box" => Some(Self::Rectangle),
            "circle" | "disc" | "disk" | "round" => Some(Self::Circle),
            "l" | "l_shape" | "lshape" => Some(Self::L),
            "polygon" | "poly" | "contour" => Some(Self::Polygon),
            _ => None,
        }
    }
}

/// One part of the cutting job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// Part id (unique in the layout).
    pub id: u32,
    /// Centre x in the sheet (base) frame, metres.
    pub x_m: f64,
    /// Centre y in the sheet (base) frame, metres.
    pub y_m: f64,
    /// Outline kind.
    pub shape: PartShape,
    /// Extent along x, metres (diameter for a circle).
    pub width_m: f64,
    /// Extent along y, metres (diameter for a circle).
    pub height_m: f64,
    /// Contour in the sheet frame, metres (DXF parts only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outline_m: Vec<[f64; 2]>,
}

/// The largest side of a sheet, metres: laser-cutting beds and the stock they take stay well
/// under it (the largest standard sheets are 6 × 2 m); a layout wider is in the wrong units.
pub const MAX_SHEET_SIDE_M: f64 = 10.0;

/// Two parts overlap when some point lies deeper than this inside both, metres: parts that share
/// a cut (common-line cutting) touch along it without overlapping; 0.5 mm is above a laser kerf
/// (0.1–0.3 mm) and well under any part.
pub const OVERLAP_TOLERANCE_M: f64 = 5e-4;

/// Arm width of an [`PartShape::L`] part as a fraction of its bounding box's smaller side.
pub const L_ARM_FRACTION: f64 = 0.45;

impl Part {
    /// Radius of the largest circle centred on the part that its bounding box holds, metres
    /// (half the smaller side).
    pub fn inscribed_radius_m(&self) -> f64 {
        0.5 * self.width_m.min(self.height_m)
    }

    /// The largest circle inside the part's material, `([x, y], radius)` in the sheet frame:
    /// the box centre and half the smaller side for rectangles and discs; for an L the circle
    /// in the corner where the arms meet (centre `c = √2·a/(1 + √2)` from both outer edges, `a`
    /// the arm width, radius `c`); for a polygon the pole of inaccessibility found on a grid
    /// and refined (the paper's "circle whose radius is proportional to the size of the part",
    /// placed where the part is).
    pub fn measuring_circle(&self) -> ([f64; 2], f64) {
        match self.shape {
            PartShape::Rectangle | PartShape::Circle if self.outline_m.is_empty() => {
                ([self.x_m, self.y_m], self.inscribed_radius_m())
            }
            PartShape::L if self.outline_m.is_empty() => {
                let a = L_ARM_FRACTION * self.width_m.min(self.height_m);
                let c = std::f64::consts::SQRT_2 * a / (1.0 + std::f64::consts::SQRT_2);
                ([self.x_m - 0.5 * self.width_m + c, self.y_m - 0.5 * self.height_m + c], c)
            }
            _ => pole_of_inaccessibility(&self.outline()).unwrap_or(([self.x_m, self.y_m], self.inscribed_radius_m())),
        }
    }

    /// The part's outline in the sheet frame: the DXF contour, the rectangle's corners or a
    /// 32-gon for a circle.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        if !self.outline_m.is_empty() {
            return self.outline_m.clone();
        }
        let (hw, hh) = (0.5 * self.width_m, 0.5 * self.height_m);
        match self.shape {
            PartShape::Circle => (0..32)
                .map(|k| {
                    let a = k as f64 / 32.0 * std::f64::consts::TAU;
                    [self.x_m + hw * a.cos(), self.y_m + hh * a.sin()]
                })
                .collect(),
            PartShape::L => {
                let a = L_ARM_FRACTION * self.width_m.min(self.height_m);
                let (x0, y0) = (self.x_m - hw, self.y_m - hh);
                vec![
                    [x0, y0],
                    [self.x_m + hw, y0],
                    [self.x_m + hw, y0 + a],
                    [x0 + a, y0 + a],
                    [x0 + a, self.y_m + hh],
                    [x0, self.y_m + hh],
                ]
            }
            _ => vec![
                [self.x_m - hw, self.y_m - hh],
                [self.x_m + hw, self.y_m - hh],
                [self.x_m + hw, self.y_m + hh],
                [self.x_m - hw, self.y_m + hh],
            ],
        }
    }
}

/// The parts of one cutting job.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Layout {
    /// Parts, in file order.
    pub parts: Vec<Part>,
    /// Where it was read from (file name, or `memory`).
    #[serde(default)]
    pub source: String,
    /// What the reader skipped or approximated (sheet outline, holes, bulges, LINE entities…).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

pub(super) fn bad(source: &str, message: impl Into<String>) -> TaskError {
    TaskError::BadInput { source_name: source.to_string(), message: message.into() }
}

impl Layout {
    /// A layout from parts built in memory (checks ids and sizes).
    pub fn new(parts: Vec<Part>) -> Result<Self, TaskError> {
        let layout = Self { parts, source: "memory".to_string(), notes: Vec::new() };
        layout.validate()?;
        Ok(layout)
    }

    /// Reads a layout, choosing the reader from the extension (`.csv`, `.json`, `.dxf`).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "csv" => {
                let text = std::fs::read_to_string(path).map_err(|e| bad(&name, format!("cannot read: {e}")))?;
                Self::from_csv_str(&text, &name)
            }
            "json" => {
                let text = std::fs::read_to_string(path).map_err(|e| bad(&name, format!("cannot read: {e}")))?;
                Self::from_json_str(&text, &name)
            }
            #[cfg(feature = "dxf")]
            "dxf" => Self::from_dxf_file(path),
            #[cfg(not(feature = "dxf"))]
            "dxf" => Err(bad(&name, "DXF layouts need sightline-tasks' `dxf` feature (on in the sightline binary)")),
            _ => Err(bad(&name, format!("unknown layout format {ext:?}: expected .csv, .json or .dxf"))),
        }
    }

    /// Parses CSV text (`source` names it in errors).
    pub fn from_csv_str(text: &str, source: &str) -> Result<Self, TaskError> {
        let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).flexible(true).from_reader(text.as_bytes());
        let headers = reader.headers().map_err(|e| bad(source, format!("row 1 (header): {e}")))?.clone();
        let column = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
        let mut columns = [0usize; 6];
        for (slot, name) in columns.iter_mut().zip(COLUMNS) {
            *slot = column(name).ok_or_else(|| {
                bad(source, format!("row 1 (header): missing column {name:?} (need {})", COLUMNS.join(",")))
            })?;
        }
        let mut parts = Vec::new();
        for (index, record) in reader.records().enumerate() {
            let row = index + 2;
            let record = record.map_err(|e| bad(source, format!("row {row}: {e}")))?;
            if record.iter().all(|f| f.is_empty()) {
                continue;
            }
            let field = |k: usize| -> Result<&str, TaskError> {
                match record.get(columns[k]) {
                    Some(v) if !v.is_empty() => Ok(v),
                    _ => Err(bad(source, format!("row {row}: missing field {}", COLUMNS[k]))),
                }
            };
            let number = |k: usize| -> Result<f64, TaskError> {
                let text = field(k)?;
                text.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(source, format!("row {row}: {} = {text:?} is not a number", COLUMNS[k])))
            };
            let id_text = field(0)?;
            let id = id_text
                .parse::<u32>()
                .map_err(|_| bad(source, format!("row {row}: id = {id_text:?} is not a whole number")))?;
            let shape_text = field(3)?;
            let shape = PartShape::parse(shape_text).ok_or_else(|| {
                bad(source, format!("row {row}: shape = {shape_text:?} (expected rectangle, circle, l or polygon)"))
            })?;
            parts.push(Part {
                id,
                x_m: number(1)?,
                y_m: number(2)?,
                shape,
                width_m: number(4)?,
                height_m: number(5)?,
                outline_m: Vec::new(),
            });
        }
        let layout = Self { parts, source: source.to_string(), notes: Vec::new() };
        layout.validate()?;
        Ok(layout)
    }

    /// Parses JSON text: an array of parts or an object with a `parts` array.
    pub fn from_json_str(text: &str, source: &str) -> Result<Self, TaskError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(source, format!("not valid JSON: {e}")))?;
        let array = match &value {
            serde_json::Value::Array(items) => items,
            serde_json::Value::Object(map) => match (map.get("parts"), map.keys().find(|k| *k != "parts")) {
                (_, Some(key)) => {
                    return Err(bad(source, format!("unknown key {key:?}: the object holds only \"parts\"")));
                }
                (Some(serde_json::Value::Array(items)), None) => items,
                _ => return Err(bad(source, "expected an array of parts or an object with a \"parts\" array")),
            },
            _ => return Err(bad(source, "expected an array of parts or an object with a \"parts\" array")),
        };
        let mut parts = Vec::with_capacity(array.len());
        for (index, item) in array.iter().enumerate() {
            let mut item = item.clone();
            if let Some(shape) = item.get("shape").and_then(|s| s.as_str()).and_then(PartShape::parse)
                && let Some(map) = item.as_object_mut()
            {
                map.insert("shape".to_string(), serde_json::to_value(shape).unwrap_or_default());
            }
            let part: Part = serde_json::from_value(item)
                .map_err(|e| bad(source, format!("part {} (index {index}): {e}", index + 1)))?;
            parts.push(part);
        }
        let layout = Self { parts, source: source.to_string(), notes: Vec::new() };
        layout.validate()?;
        Ok(layout)
    }

    /// Checks unique ids, finite positions, positive sizes, the span (at most
    /// [`MAX_SHEET_SIDE_M`]) and that no two parts overlap.
    pub fn validate(&self) -> Result<(), TaskError> {
        if self.parts.is_empty() {
            return Err(bad(&self.source, "the layout has no parts"));
        }
        let mut ids: Vec<u32> = self.parts.iter().map(|p| p.id).collect();
        ids.sort_unstable();
        if let Some(pair) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(&self.source, format!("part id {} appears twice", pair[0])));
        }
        for p in &self.parts {
            if !(p.x_m.is_finite() && p.y_m.is_finite()) {
                return Err(bad(&self.source, format!("part {}: centre is not finite", p.id)));
            }
            if !(p.width_m > 0.0 && p.height_m > 0.0 && p.width_m.is_finite() && p.height_m.is_finite()) {
                return Err(bad(
                    &self.source,
                    format!("part {}: size {} × {} m is not positive", p.id, p.width_m, p.height_m),
                ));
            }
        }
        let (lo, hi) = self.bounds();
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        if w > MAX_SHEET_SIDE_M || h > MAX_SHEET_SIDE_M {
            return Err(bad(
                &self.source,
                format!(
                    "the parts span {w:.3} × {h:.3} m, more than any sheet ({MAX_SHEET_SIDE_M} m): positions and sizes \
                     are metres"
                ),
            ));
        }
        self.check_overlaps()
    }

    /// Refuses two parts that overlap (by more than [`OVERLAP_TOLERANCE_M`]): both would be
    /// measured on the same pixels and could both be picked. Pairs whose boxes overlap (a sweep
    /// along x) are filled on a common grid of the boxes' intersection (at most 256 cells a side,
    /// at least 0.25 mm a cell) and overlap when a cell centre lies deep enough inside both.
    fn check_overlaps(&self) -> Result<(), TaskError> {
        let outlines: Vec<Vec<[f64; 2]>> = self.parts.iter().map(Part::outline).collect();
        let boxes: Vec<([f64; 2], [f64; 2])> = outlines.iter().map(|o| bounding_box(o)).collect();
        let mut order: Vec<usize> = (0..self.parts.len()).collect();
        order.sort_by(|&a, &b| boxes[a].0[0].total_cmp(&boxes[b].0[0]));
        for (k, &a) in order.iter().enumerate() {
            for &b in &order[k + 1..] {
                if boxes[b].0[0] >= boxes[a].1[0] {
                    break;
                }
                let lo = [boxes[a].0[0].max(boxes[b].0[0]), boxes[a].0[1].max(boxes[b].0[1])];
                let hi = [boxes[a].1[0].min(boxes[b].1[0]), boxes[a].1[1].min(boxes[b].1[1])];
                if hi[1] <= lo[1] {
                    continue;
                }
                let cell = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 256.0).max(2.5e-4);
                let grid = Grid::covering(lo, hi, cell);
                let in_a = cells_at_least(&outlines[a], &grid, OVERLAP_TOLERANCE_M);
                let in_b = cells_at_least(&outlines[b], &grid, OVERLAP_TOLERANCE_M);
                if let Some(index) = (0..in_a.len()).find(|&i| in_a[i] && in_b[i]) {
                    let at = grid.centre(index % grid.cols, index / grid.cols);
                    let (p, q) = (&self.parts[a], &self.parts[b]);
                    let (first, second) = if p.id < q.id { (p.id, q.id) } else { (q.id, p.id) };
                    return Err(bad(
                        &self.source,
                        format!(
                            "parts {first} and {second} overlap (both cover ({:.1}, {:.1}) mm): two parts cannot lie at \
                             the same place",
                            1e3 * at[0],
                            1e3 * at[1]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The part with this id.
    pub fn part(&self, id: u32) -> Option<&Part> {
        self.parts.iter().find(|p| p.id == id)
    }

    /// Bounding box of all parts in the sheet frame: `([x_min, y_min], [x_max, y_max])`.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in &self.parts {
            lo[0] = lo[0].min(p.x_m - 0.5 * p.width_m);
            lo[1] = lo[1].min(p.y_m - 0.5 * p.height_m);
            hi[0] = hi[0].max(p.x_m + 0.5 * p.width_m);
            hi[1] = hi[1].max(p.y_m + 0.5 * p.height_m);
        }
        (lo, hi)
    }

    /// Writes the layout as CSV (`id,x_m,y_m,shape,width_m,height_m`).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("id,x_m,y_m,shape,width_m,height_m\n");
        for p in &self.parts {
            let shape = match p.shape {
                PartShape::Rectangle => "rectangle",
                PartShape::Circle => "circle",
                PartShape::L => "l",
                PartShape::Polygon => "polygon",
            };
            out.push_str(&format!("{},{},{},{},{},{}\n", p.id, p.x_m, p.y_m, shape, p.width_m, p.height_m));
        }
        out
    }
}

const COLUMNS: [&str; 6] = ["id", "x_m", "y_m", "shape", "width_m", "height_m"];

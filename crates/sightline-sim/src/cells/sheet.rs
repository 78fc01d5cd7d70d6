//! Seed 003: laser-cut parts in a metal sheet on a slatted support, seen by a Kinect v1 at
//! 1.0–1.7 m, obliquely.
//!
//! Base frame = sheet frame, as the paper: xOy on the sheet's top surface, z up, origin at a sheet
//! corner, the sheet covering [0, `sheet_width_m`] × [0, `sheet_height_m`], 3 mm thick. The
//! support is a row of vertical sawtooth slats (the "vertical triangles" of Fig. 1a) every
//! `slat_pitch_m` under the sheet. Each part of the layout is cut out of the sheet (0.5 mm kerf)
//! and is `aligned` (flush), `tilted` (rotated by `tilt_deg` about a horizontal axis through its
//! centre, the axis at a random or given azimuth), `fallen` (lying on the tray under the support,
//! up to 30 mm off and turned) or `absent` (already picked).
//!
//! A tilted part lies on the slats: where its underside dips below a tooth, the tooth is cut down
//! to 1 mm under it (slats burnt and worn where parts tip are what makes them tip, seed 003 §1),
//! so no tooth passes through a part. Before, the teeth showed through tilted parts up to 16 mm
//! above and below their surface and pulled every Table 1 reading low by up to 1.2°.
//!
//! Ground truth carries what the depth camera could know, ray-cast on 5 mm grids: `seen_top`, the
//! fraction of a part's top it can measure wherever the part lies (in view, not hidden, and met
//! within the depth model's grazing limit: a part tilted away from the camera can be seen edge-on
//! beyond it), and for an empty cut-out (fallen or absent part) `seen_landing_zone`, that of the
//! landing zone (the footprint grown by 30 mm, on the tray). Fractions in 0..=1.
//!
//! Layout: built-in grid (`grid_cols` × `grid_rows`, shapes cycling rect, disc, L) or a CSV file
//! `id,x_m,y_m,shape,width_m,height_m` (`shape` = rect | disc | l; a disc's diameter is its
//! width; an L is its bounding box with the (+x, +y) quadrant removed down to arms of 45 % of the
//! smaller side). The generator writes the layout it used as `layout.csv`.
//!
//! Camera: looks at the sheet centre from `distance_m` at `elevation_deg` above the sheet and
//! `azimuth_deg` around z (0 = from −x), so parts near the camera are at ≈ 1.1 m and far ones at
//! ≈ 1.7 m with the defaults (Table 1 of the paper: 1.0 m to 1.7 m).

use super::{CellScene, GtItem, check_range, frame_seed, kinect_v1_rig, look_at};
use crate::desc::{Light, Material, SceneDesc, Shape};
use crate::sensor::color::ColorSensor;
use crate::sensor::depth::DepthModel;
use crate::{CellKind, SimError};
use nalgebra::{Matrix3, Unit, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sightline_geometry::polygon::signed_edge_distance;
use sightline_geometry::{Point3, RigidTransform, Vector3};
use sightline_scene::GtObject;
use std::path::PathBuf;

/// Knobs of the sheet cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SheetConfig {
    /// Layout CSV file; empty = the built-in grid.
    pub layout: String,
    /// Built-in grid columns (along x).
    pub grid_cols: u32,
    /// Built-in grid rows (along y).
    pub grid_rows: u32,
    /// Sheet size along x, metres.
    pub sheet_width_m: f64,
    /// Sheet size along y, metres.
    pub sheet_height_m: f64,
    /// Sheet and part thickness, metres.
    pub thickness_m: f64,
    /// Slat spacing, metres.
    pub slat_pitch_m: f64,
    /// State per part in layout order (`aligned`, `tilted`, `fallen`, `absent`); empty = random.
    pub states: Vec<String>,
    /// Probability of a tilted part when states are random.
    pub p_tilted: f64,
    /// Probability of a fallen part when states are random.
    pub p_fallen: f64,
    /// Probability of an absent part when states are random.
    pub p_absent: f64,
    /// Tilt of every tilted part, degrees; 0 = uniform in [`tilt_min_deg`, `tilt_max_deg`].
    pub tilt_deg: f64,
    /// Tilt per part in layout order, degrees (overrides `tilt_deg` where given and > 0).
    pub tilts_deg: Vec<f64>,
    /// Smallest random tilt, degrees.
    pub tilt_min_deg: f64,
    /// Largest random tilt, degrees.
    pub tilt_max_deg: f64,
    /// Azimuth of every tilt axis in xOy, degrees; negative = random.
    pub tilt_axis_deg: f64,
    /// Camera distance to the sheet centre, metres.
    pub distance_m: f64,
    /// Camera elevation above the sheet plane, degrees.
    pub elevation_deg: f64,
    /// Camera azimuth around z, degrees (0 = from −x).
    pub azimuth_deg: f64,
    /// `kinect_v1` or `ideal`.
    pub depth_model: String,
    /// Store depth PNGs as raw 11-bit Kinect values (else millimetres).
    pub raw_depth: bool,
    /// Color exposure.
    pub exposure: f64,
    /// Sensor noise on or off.
    pub noise: bool,
    /// Every frame shows the same arrangement (consecutive captures of one sheet, as the
    /// temporal median of seed 003 assumes), only the sensor noise differs; `false` draws a new
    /// arrangement of states and tilts for every frame.
    pub static_scene: bool,
}

impl Default for SheetConfig {
    fn default() -> Self {
        Self {
            layout: String::new(),
            grid_cols: 4,
            grid_rows: 3,
            sheet_width_m: 1.2,
            sheet_height_m: 0.8,
            thickness_m: 0.003,
            slat_pitch_m: 0.05,
            states: Vec::new(),
            p_tilted: 0.3,
            p_fallen: 0.1,
            p_absent: 0.1,
            tilt_deg: 0.0,
            tilts_deg: Vec::new(),
            tilt_min_deg: 8.0,
            tilt_max_deg: 30.0,
            tilt_axis_deg: -1.0,
            distance_m: 1.35,
            elevation_deg: 50.0,
            azimuth_deg: 0.0,
            depth_model: "kinect_v1".into(),
            raw_depth: true,
            exposure: 1.3,
            noise: true,
            static_scene: true,
        }
    }
}

/// One part of a cutting layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayoutPart {
    /// Part id.
    pub id: u32,
    /// Centre x in the sheet frame, metres.
    pub x_m: f64,
    /// Centre y in the sheet frame, metres.
    pub y_m: f64,
    /// `rect`, `disc` or `l`.
    pub shape: String,
    /// Extent along x (disc: diameter), metres.
    pub width_m: f64,
    /// Extent along y, metres.
    pub height_m: f64,
}

impl LayoutPart {
    /// The outline in part coordinates (centred), counter-clockwise, metres.
    pub fn outline(&self, grow: f64) -> Vec<[f64; 2]> {
        let (hw, hh) = (self.width_m / 2.0 + grow, self.height_m / 2.0 + grow);
        match self.shape.as_str() {
            "disc" => (0..48)
                .map(|i| {
                    let a = i as f64 / 48.0 * std::f64::consts::TAU;
                    [hw * a.cos(), hw * a.sin()]
                })
                .collect(),
            "l" => {
                let arm = 0.45 * self.width_m.min(self.height_m) + 2.0 * grow;
                vec![[-hw, -hh], [hw, -hh], [hw, -hh + arm], [-hw + arm, -hh + arm], [-hw + arm, hh], [-hw, hh]]
            }
            _ => vec![[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]],
        }
    }
}

const KERF: f64 = 0.0005;

/// A fallen part lands up to this far from straight below its cut-out along x and y, metres.
const FALL_SLIDE_M: f64 = 0.03;

/// Where one part of the layout ended up.
struct Placement {
    /// `aligned`, `tilted`, `fallen` or `absent`.
    state: &'static str,
    /// Tilt for a tilted part, degrees.
    tilt_deg: f64,
    /// Horizontal tilt axis (unit).
    axis: Vector3,
    /// Pose of the centre of its top surface.
    base_from_part: RigidTransform,
}

/// A slat's outline in its own plane (u along the slat = base y, v up from its bottom): `teeth`
/// teeth of pitch `tooth` (a multiple of 4 mm), tips at `height` and valleys 20 mm lower, each
/// point no higher than `cap(u)` where that is given (under a tilted part, at least 5 mm left).
/// Sampled at the tips and valleys and every 2 mm near a cut.
fn slat_outline(teeth: usize, tooth: f64, height: f64, cap: impl Fn(f64) -> Option<f64>) -> Vec<[f64; 2]> {
    const STEP_M: f64 = 0.002;
    let half_tooth = (0.5 * tooth / STEP_M).round() as usize;
    let mut outline = vec![[0.0, 0.0]];
    let samples = teeth * 2 * half_tooth;
    let length = samples as f64 * STEP_M;
    let mut previous_cut = false;
    for k in 0..=samples {
        let u = k as f64 * STEP_M;
        let phase = (k % (2 * half_tooth)) as f64 / (2 * half_tooth) as f64;
        let sawtooth = height - 0.02 * (2.0 * (phase - 0.5)).abs();
        let v = cap(u).map_or(sawtooth, |c| sawtooth.min(c).max(0.005));
        let cut = v < sawtooth - 1e-9;
        if cut || previous_cut || k % half_tooth == 0 {
            outline.push([u, v]);
        }
        previous_cut = cut;
    }
    outline.push([length, 0.0]);
    outline
}

/// Height (base z) of a placed part's underside above the point (x, `y`) for x at either face
/// `xs` of a slat, the lower one; `None` where neither meets `outline` (part coordinates).
fn underside_z(
    outline: &[[f64; 2]],
    base_from_part: &RigidTransform,
    thickness: f64,
    xs: [f64; 2],
    y: f64,
) -> Option<f64> {
    let r = base_from_part.rotation_matrix();
    let (e1, e2) = (r.column(0), r.column(1));
    let origin = base_from_part.transform_point(&Point3::new(0.0, 0.0, -thickness));
    let det = e1.x * e2.y - e2.x * e1.y;
    if det.abs() < 1e-9 {
        return None;
    }
    xs.iter()
        .filter_map(|&x| {
            let (dx, dy) = (x - origin.x, y - origin.y);
            let u = (dx * e2.y - e2.x * dy) / det;
            let v = (e1.x * dy - dx * e1.y) / det;
            (signed_edge_distance(outline, [u, v]) >= 0.0).then(|| origin.z + u * e1.z + v * e2.z)
        })
        .reduce(f64::min)
}

/// Points of a 5 mm grid inside `outline` or within `reach` metres of it (part coordinates).
fn floor_grid(outline: &[[f64; 2]], reach: f64) -> impl Iterator<Item = [f64; 2]> + '_ {
    const STEP_M: f64 = 0.005;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for q in outline {
        for k in 0..2 {
            lo[k] = lo[k].min(q[k] - reach);
            hi[k] = hi[k].max(q[k] + reach);
        }
    }
    let (nx, ny) = (((hi[0] - lo[0]) / STEP_M) as usize, ((hi[1] - lo[1]) / STEP_M) as usize);
    (0..=ny)
        .flat_map(move |j| (0..=nx).map(move |i| [lo[0] + i as f64 * STEP_M, lo[1] + j as f64 * STEP_M]))
        .filter(move |p| -signed_edge_distance(outline, *p) <= reach)
}

impl SheetConfig {
    /// The defaults with `key=value` overrides applied and checked.
    pub fn from_overrides(overrides: &[(String, String)]) -> Result<Self, SimError> {
        let config: Self = crate::knobs::apply("sheet", &Self::default(), overrides)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every knob's range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("sheet_width_m", self.sheet_width_m, 0.2, 4.0)?;
        check_range("sheet_height_m", self.sheet_height_m, 0.2, 4.0)?;
        check_range("thickness_m", self.thickness_m, 0.0005, 0.03)?;
        check_range("slat_pitch_m", self.slat_pitch_m, 0.01, 0.5)?;
        check_range("tilt_deg", self.tilt_deg, 0.0, 80.0)?;
        check_range("tilt_min_deg", self.tilt_min_deg, 0.0, 80.0)?;
        check_range("tilt_max_deg", self.tilt_max_deg, self.tilt_min_deg, 80.0)?;
        check_range("distance_m", self.distance_m, 0.5, 4.0)?;
        check_range("elevation_deg", self.elevation_deg, 10.0, 90.0)?;
        check_range("exposure", self.exposure, 0.01, 100.0)?;
        for (key, p) in [("p_tilted", self.p_tilted), ("p_fallen", self.p_fallen), ("p_absent", self.p_absent)] {
            check_range(key, p, 0.0, 1.0)?;
        }
        if self.p_tilted + self.p_fallen + self.p_absent > 1.0 {
            return Err(SimError::bad("p_tilted", self.p_tilted, "p_tilted + p_fallen + p_absent exceeds 1"));
        }
        if let Some(s) = self.states.iter().find(|s| !["aligned", "tilted", "fallen", "absent"].contains(&s.as_str())) {
            return Err(SimError::bad("states", s, "expected aligned, tilted, fallen or absent"));
        }
        if !["kinect_v1", "ideal"].contains(&self.depth_model.as_str()) {
            return Err(SimError::bad("depth_model", &self.depth_model, "expected kinect_v1 or ideal"));
        }
        if self.grid_cols == 0 || self.grid_rows == 0 || self.grid_cols * self.grid_rows > 400 {
            return Err(SimError::bad("grid_cols", self.grid_cols, "grid must have 1–400 parts"));
        }
        let parts = self.parts()?;
        if !self.states.is_empty() && self.states.len() != parts.len() {
            return Err(SimError::bad(
                "states",
                self.states.join(","),
                format!("give one state per part ({})", parts.len()),
            ));
        }
        Ok(())
    }

    /// The layout: read from `layout` or the built-in grid.
    pub fn parts(&self) -> Result<Vec<LayoutPart>, SimError> {
        if self.layout.is_empty() {
            let (cols, rows) = (self.grid_cols as usize, self.grid_rows as usize);
            let (cw, ch) = (self.sheet_width_m / cols as f64, self.sheet_height_m / rows as f64);
            let mut parts = Vec::new();
            for r in 0..rows {
                for c in 0..cols {
                    let k = r * cols + c;
                    let shape = ["rect", "disc", "l"][k % 3];
                    let s = 0.7 * cw.min(ch);
                    let (w, h) = match shape {
                        "rect" => (s, 0.7 * s),
                        _ => (s * 0.85, s * 0.85),
                    };
                    parts.push(LayoutPart {
                        id: k as u32 + 1,
                        x_m: (c as f64 + 0.5) * cw,
                        y_m: (r as f64 + 0.5) * ch,
                        shape: shape.to_string(),
                        width_m: w,
                        height_m: if shape == "disc" { w } else { h },
                    });
                }
            }
            return Ok(parts);
        }
        let path = PathBuf::from(&self.layout);
        let text = std::fs::read_to_string(&path).map_err(|source| SimError::Io {
            action: "reading",
            path: path.clone(),
            source,
        })?;
        let mut parts = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || (n == 0 && line.starts_with("id")) {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let bad =
                |reason: String| SimError::Parse { path: path.clone(), reason: format!("line {}: {reason}", n + 1) };
            if f.len() != 6 {
                return Err(bad(format!("expected 6 columns id,x_m,y_m,shape,width_m,height_m, got {}", f.len())));
            }
            let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(format!("{:?} is not a number", f[i])));
            let shape = f[3].to_ascii_lowercase();
            if !["rect", "disc", "l"].contains(&shape.as_str()) {
                return Err(bad(format!("shape {:?} is not rect, disc or l", f[3])));
            }
            let part = LayoutPart {
                id: f[0].parse().map_err(|_| bad(format!("id {:?} is not an integer", f[0])))?,
                x_m: num(1)?,
                y_m: num(2)?,
                shape,
                width_m: num(4)?,
                height_m: num(5)?,
            };
            if !(part.width_m > 0.0 && part.height_m > 0.0) {
                return Err(bad("sizes must be positive".to_string()));
            }
            parts.push(part);
        }
        Ok(parts)
    }

    /// The layout as `layout.csv` text.
    pub fn layout_csv(&self) -> Result<String, SimError> {
        let mut out = String::from("id,x_m,y_m,shape,width_m,height_m\n");
        for p in self.parts()? {
            out += &format!("{},{},{},{},{},{}\n", p.id, p.x_m, p.y_m, p.shape, p.width_m, p.height_m);
        }
        Ok(out)
    }

    /// The state and pose of part `k` (the arrangement's random draws, in layout order).
    fn place(&self, k: usize, part: &LayoutPart, tray_z: f64, rng: &mut ChaCha8Rng) -> Placement {
        let t = self.thickness_m;
        let state = if self.states.is_empty() {
            let r: f64 = rng.random();
            if r < self.p_absent {
                "absent"
            } else if r < self.p_absent + self.p_fallen {
                "fallen"
            } else if r < self.p_absent + self.p_fallen + self.p_tilted {
                "tilted"
            } else {
                "aligned"
            }
        } else {
            match self.states[k].as_str() {
                "tilted" => "tilted",
                "fallen" => "fallen",
                "absent" => "absent",
                _ => "aligned",
            }
        };
        let random_tilt: f64 = rng.random_range(self.tilt_min_deg..=self.tilt_max_deg);
        let random_axis: f64 = rng.random_range(0.0..180.0);
        let fall: (f64, f64, f64) = (
            rng.random_range(-FALL_SLIDE_M..FALL_SLIDE_M),
            rng.random_range(-FALL_SLIDE_M..FALL_SLIDE_M),
            rng.random_range(0.0..360.0),
        );
        let tilt_deg = match (self.tilts_deg.get(k), self.tilt_deg) {
            (Some(v), _) if *v > 0.0 => *v,
            (_, v) if v > 0.0 => v,
            _ => random_tilt,
        };
        let axis_deg = if self.tilt_axis_deg >= 0.0 { self.tilt_axis_deg } else { random_axis };
        let axis = Vector3::new(axis_deg.to_radians().cos(), axis_deg.to_radians().sin(), 0.0);
        // Part frame: origin at the centre of its top surface.
        let base_from_part = match state {
            "tilted" => {
                let r = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), tilt_deg.to_radians());
                RigidTransform::from_translation(Vector3::new(part.x_m, part.y_m, -t / 2.0))
                    * RigidTransform::from_parts(r, Vector3::zeros())
                    * RigidTransform::from_translation(Vector3::new(0.0, 0.0, t / 2.0))
            }
            "fallen" => RigidTransform::from_parts(
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), fall.2.to_radians()),
                Vector3::new(part.x_m + fall.0, part.y_m + fall.1, tray_z + t),
            ),
            _ => RigidTransform::from_translation(Vector3::new(part.x_m, part.y_m, 0.0)),
        };
        Placement { state, tilt_deg, axis, base_from_part }
    }

    pub(crate) fn scene(&self, seed: u64, frame_index: usize) -> Result<CellScene, SimError> {
        let arrangement_frame = if self.static_scene { 0 } else { frame_index };
        let mut rng = ChaCha8Rng::seed_from_u64(frame_seed(seed, CellKind::Sheet, arrangement_frame));
        let parts = self.parts()?;
        let t = self.thickness_m;
        let mut d = SceneDesc { background: [0.2, 0.2, 0.22], ..Default::default() };
        let steel = d.add_material(Material::glossy([0.50, 0.51, 0.53], 0.25, 35.0).with_ir(0.45));
        let slat_mat = d.add_material(Material::glossy([0.35, 0.33, 0.30], 0.15, 20.0));
        let tray = d.add_material(Material::matte([0.12, 0.12, 0.13]));
        let (w, h) = (self.sheet_width_m, self.sheet_height_m);

        // Sheet with the cut-outs.
        let holes: Vec<Vec<[f64; 2]>> =
            parts.iter().map(|p| p.outline(KERF).into_iter().map(|q| [q[0] + p.x_m, q[1] + p.y_m]).collect()).collect();
        d.add(
            Shape::Prism { outline: vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]], holes, thickness: t },
            steel,
            RigidTransform::from_translation(Vector3::new(0.0, 0.0, -t)),
        );
        let slat_h = 0.15;
        let tray_z = -t - slat_h - 0.05;
        let placed: Vec<Placement> =
            parts.iter().enumerate().map(|(k, part)| self.place(k, part, tray_z, &mut rng)).collect();

        // Sawtooth slats along y, tips touching the sheet's underside, cut down where a tilted
        // part dips into them.
        let tooth = 0.04;
        let slat_t = 0.002;
        let slat_rot = RigidTransform::from_matrix_parts(
            Matrix3::from_columns(&[Vector3::y(), Vector3::z(), Vector3::x()]),
            Vector3::zeros(),
        )?;
        let teeth = (h / tooth).ceil() as usize;
        // Tilted parts' outlines grown by 2 mm (what a tooth must keep clear of) and poses.
        let tilted: Vec<(Vec<[f64; 2]>, &RigidTransform)> = parts
            .iter()
            .zip(&placed)
            .filter(|(_, p)| p.state == "tilted")
            .map(|(part, p)| (part.outline(0.002), &p.base_from_part))
            .collect();
        let mut x = self.slat_pitch_m / 2.0;
        while x < w {
            // A tooth ends 1 mm under a tilted part's underside (in the slat's frame, bottom at 0).
            let outline = slat_outline(teeth, tooth, slat_h, |y| {
                tilted
                    .iter()
                    .filter_map(|(outline, pose)| underside_z(outline, pose, t, [x, x + slat_t], y))
                    .reduce(f64::min)
                    .map(|z| z - 0.001 + t + slat_h)
            });
            d.add(
                Shape::Prism { outline, holes: vec![], thickness: slat_t },
                slat_mat,
                RigidTransform::from_translation(Vector3::new(x, 0.0, -t - slat_h)) * slat_rot,
            );
            x += self.slat_pitch_m;
        }
        d.add(Shape::Plane, tray, RigidTransform::from_translation(Vector3::new(0.0, 0.0, tray_z)));

        // Parts.
        let mut items = Vec::new();
        for (part, placement) in parts.iter().zip(&placed) {
            let Placement { state, tilt_deg, axis, base_from_part } = placement;
            let (state, base_from_part) = (*state, *base_from_part);
            if state != "absent" {
                d.add_tagged(
                    Shape::Prism { outline: part.outline(0.0), holes: vec![], thickness: t },
                    steel,
                    base_from_part * RigidTransform::from_translation(Vector3::new(0.0, 0.0, -t)),
                    format!("part {}", part.id),
                );
            }
            let mut gt = GtObject::new(part.id, "part", base_from_part);
            gt.state = Some(state.to_string());
            gt.tilt_deg = match state {
                "tilted" => Some(*tilt_deg),
                "aligned" => Some(0.0),
                _ => None,
            };
            if state == "tilted" {
                gt.attributes.insert("tilt_axis".into(), serde_json::json!([axis.x, axis.y, axis.z]));
            }
            gt.attributes.insert("shape".into(), serde_json::json!(part.shape));
            let nominal = Point3::new(part.x_m, part.y_m, 0.0);
            gt.attributes.insert("layout_centre".into(), serde_json::json!([nominal.x, nominal.y, nominal.z]));
            let mut item = GtItem::new(gt);
            // What the depth camera could know: the part's top wherever it lies, and for an
            // empty cut-out the floor where a falling part lands.
            let zone = part.outline(0.0);
            if state != "absent" {
                let top = floor_grid(&zone, 0.0).map(|[x, y]| base_from_part.transform_point(&Point3::new(x, y, 0.0)));
                item.depth_samples.insert("top".into(), top.collect());
            }
            if matches!(state, "fallen" | "absent") {
                let landing = floor_grid(&zone, FALL_SLIDE_M)
                    .map(|[x, y]| Point3::new(part.x_m + x, part.y_m + y, tray_z))
                    .collect();
                item.depth_samples.insert("landing_zone".into(), landing);
            }
            if state != "absent" {
                item.points.insert("part_centre".into(), base_from_part.transform_point(&Point3::origin()));
                let (hw, hh) = (part.width_m / 2.0, part.height_m / 2.0);
                item.corners = [(-hw, hh), (hw, hh), (hw, -hh), (-hw, -hh)]
                    .iter()
                    .map(|(x, y)| base_from_part.transform_point(&Point3::new(*x, *y, 0.0)))
                    .collect();
            }
            items.push(item);
        }

        d.lights.push(Light::Ambient { irradiance: [0.30, 0.30, 0.31] });
        d.lights.push(Light::Directional {
            direction: Vector3::new(0.2, 0.3, -1.0),
            irradiance: [0.55, 0.55, 0.52],
            shadows: true,
        });

        let centre = Point3::new(w / 2.0, h / 2.0, 0.0);
        let (e, a) = (self.elevation_deg.to_radians(), self.azimuth_deg.to_radians());
        let eye = centre + self.distance_m * Vector3::new(-e.cos() * a.cos(), -e.cos() * a.sin(), e.sin());
        let up = if self.elevation_deg > 89.0 { Vector3::x() } else { Vector3::z() };
        let world_from_color = look_at(eye, centre, up)?;
        let model = if self.depth_model == "ideal" { DepthModel::Ideal } else { DepthModel::kinect_v1() };
        let (color, depth) = kinect_v1_rig(world_from_color, model, self.raw_depth);
        let sensor = ColorSensor { exposure: self.exposure as f32, noise: self.noise, ..ColorSensor::default() };
        Ok(CellScene { desc: d, color, sensor, depth: Some(depth), items })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::CompiledScene;

    /// A tilted part lies on the slats: straight down through its cut-out, the first surface a
    /// ray meets is the part's top, on the plane of its ground-truth pose, over its whole
    /// outline but a 5 mm margin (before the teeth were cut down, they poked through the lower
    /// half of every steeply tilted part).
    #[test]
    fn no_tooth_passes_through_a_tilted_part() {
        let config = SheetConfig {
            states: vec!["tilted".into(); 12],
            tilt_deg: 30.0,
            noise: false,
            depth_model: "ideal".into(),
            ..SheetConfig::default()
        };
        let cell = config.scene(7, 0).unwrap();
        let scene = CompiledScene::new(&cell.desc).unwrap();
        let parts = config.parts().unwrap();
        let mut checked = 0;
        for (part, item) in parts.iter().zip(&cell.items) {
            let pose = item.gt.base_from_object;
            let (normal, origin) = (pose.transform_vector(&Vector3::z()), pose.transform_point(&Point3::origin()));
            let outline = part.outline(-0.005);
            for [u, v] in floor_grid(&outline, 0.0).step_by(7) {
                // The top surface point of part coordinates (u, v) and the vertical ray onto it.
                let top = pose.transform_point(&Point3::new(u, v, 0.0));
                let from = Point3::new(top.x, top.y, 1.0);
                let hit = scene.tracer.intersect(&from, &-Vector3::z(), 2.0).expect("a surface below");
                let expected = origin.z - (normal.x * (top.x - origin.x) + normal.y * (top.y - origin.y)) / normal.z;
                assert!(
                    (hit.point.z - expected).abs() < 1e-6,
                    "part {} at ({u:.3}, {v:.3}): first surface at z = {:.4} m, its top at {:.4} m",
                    part.id,
                    hit.point.z,
                    expected
                );
                checked += 1;
            }
        }
        assert!(checked > 1000, "{checked} rays");
    }
}

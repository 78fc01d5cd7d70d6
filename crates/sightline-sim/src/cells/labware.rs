//! Seed 000: multiple labware on a wide workstation seen by a Kinect V2 on a mobile robot.
//!
//! Base frame: the robot base on the floor, x forward (towards the bench), y left, z up. The bench
//! top is at 0.75 m; positions P1…P8 run left to right (P1 at +y) at a 0.15 m pitch along the
//! bench, each with a holder plate and, in front of it, a placing mark (Fig. 18) flat on the
//! bench. Occupied positions carry a 6-tube rack (SBS footprint 127.8 × 85.5 mm, tubes with
//! coloured caps standing 35 mm proud, so a rack without lid looks different from each position),
//! optionally with a lid printed with a mark (Fig. 12 dark, or Fig. 16 red-white).
//!
//! The paper gives no numbers for the Kinect holder; it requires that the whole bench is in view
//! with every target beyond the V2's 0.5 m minimum (§3). Defaults: the color camera 1.25 m above
//! the floor, tilted 30° down, 0.75 m behind the labware row, which puts the row at ≈ 0.85 m and
//! P1/P8 near the depth camera's horizontal field edge — where the paper's rates drop. The
//! robot–bench distance error is uniform in ±`distance_error_m` (±3 cm, §4.1).
//!
//! Lighting: `N` room light (ambient + a diffuse overhead bank); `N_L` adds the glossy ceiling
//! lamp, a 1.2 × 0.3 m panel whose mirror image lands on the bench and lids and saturates; `sun`
//! adds sunlight through a window on the left, a bright patch with hard edges over P1–P3.

use super::{CellScene, GtItem, check_range, frame_seed, kinect_v2_rig, look_at, pose_xyz_yaw};
use crate::desc::{Light, Material, SceneDesc, Shape, TextureDesc};
use crate::sensor::color::ColorSensor;
use crate::sensor::depth::DepthModel;
use crate::{CellKind, SimError};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sightline_geometry::{Point3, RigidTransform, Vector3};
use sightline_marks::{LID_CATALOG_SIZE, MarkKind};
use sightline_scene::GtObject;

/// Knobs of the labware cell (all settable by name as `key=value`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabwareConfig {
    /// `N`, `N_L` (glossy ceiling light) or `sun`.
    pub lighting: String,
    /// Occupied positions, 1–8.
    pub positions: Vec<u32>,
    /// Racks carry lids with marks; without, the bare tube racks are seen.
    pub lids: bool,
    /// `dark` (Fig. 12), `red_white` (Fig. 16) or `mixed`.
    pub mark_style: String,
    /// Mark id per occupied position, in order; empty = distinct random ids from the catalog.
    pub mark_ids: Vec<u32>,
    /// How many occupied positions carry a decoy mark instead of a catalog mark.
    pub decoys: u32,
    /// Fraction of one mark's width covered by an occluding card (0 = none, < 1).
    pub occlusion: f64,
    /// Position whose mark is occluded (0 = a random occupied one).
    pub occluded_position: u32,
    /// Robot–bench distance error, uniform ±, metres.
    pub distance_error_m: f64,
    /// Nominal horizontal distance from the camera to the labware row, metres.
    pub bench_distance_m: f64,
    /// Color camera height above the floor, metres.
    pub camera_height_m: f64,
    /// Camera tilt below the horizontal, degrees.
    pub camera_tilt_deg: f64,
    /// Distance between positions, metres.
    pub position_pitch_m: f64,
    /// Placing marks in front of the holders.
    pub holder_marks: bool,
    /// Random shift of each rack in its holder, metres (uniform ±).
    pub placement_jitter_m: f64,
    /// Random yaw of each rack in its holder, degrees (uniform ±).
    pub yaw_jitter_deg: f64,
    /// x of the glossy ceiling lamp (N_L), metres.
    pub lamp_x_m: f64,
    /// `kinect_v2` or `ideal`.
    pub depth_model: String,
    /// Color exposure (radiance that saturates = 1/exposure).
    pub exposure: f64,
    /// Sensor noise on or off.
    pub noise: bool,
    /// Optical blur σ, pixels.
    pub blur_px: f64,
    /// Print marks as flat white on black lids (tests of corner ground truth).
    pub flat_marks: bool,
}

impl Default for LabwareConfig {
    fn default() -> Self {
        Self {
            lighting: "N".into(),
            positions: (1..=8).collect(),
            lids: true,
            mark_style: "dark".into(),
            mark_ids: Vec::new(),
            decoys: 0,
            occlusion: 0.0,
            occluded_position: 0,
            distance_error_m: 0.03,
            bench_distance_m: 0.75,
            camera_height_m: 1.25,
            camera_tilt_deg: 30.0,
            position_pitch_m: 0.15,
            holder_marks: true,
            placement_jitter_m: 0.003,
            yaw_jitter_deg: 2.0,
            lamp_x_m: 3.0,
            depth_model: "kinect_v2".into(),
            exposure: 1.2,
            noise: true,
            blur_px: 0.6,
            flat_marks: false,
        }
    }
}

const BENCH_TOP_Z: f64 = 0.75;

impl LabwareConfig {
    /// The defaults with `key=value` overrides applied and checked.
    pub fn from_overrides(overrides: &[(String, String)]) -> Result<Self, SimError> {
        let config: Self = crate::knobs::apply("labware", &Self::default(), overrides)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every knob's range.
    pub fn validate(&self) -> Result<(), SimError> {
        if !["N", "N_L", "sun"].contains(&self.lighting.as_str()) {
            return Err(SimError::bad("lighting", &self.lighting, "expected N, N_L or sun"));
        }
        if !["dark", "red_white", "mixed"].contains(&self.mark_style.as_str()) {
            return Err(SimError::bad("mark_style", &self.mark_style, "expected dark, red_white or mixed"));
        }
        if !["kinect_v2", "ideal"].contains(&self.depth_model.as_str()) {
            return Err(SimError::bad("depth_model", &self.depth_model, "expected kinect_v2 or ideal"));
        }
        if let Some(p) = self.positions.iter().find(|p| !(1..=8).contains(*p)) {
            return Err(SimError::bad("positions", p, "positions are 1–8"));
        }
        let mut sorted = self.positions.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != self.positions.len() {
            return Err(SimError::bad("positions", format!("{:?}", self.positions), "a position is listed twice"));
        }
        if !self.mark_ids.is_empty() && self.mark_ids.len() != self.positions.len() {
            return Err(SimError::bad(
                "mark_ids",
                format!("{:?}", self.mark_ids),
                format!("give one id per occupied position ({})", self.positions.len()),
            ));
        }
        if let Some(id) = self.mark_ids.iter().find(|id| !(1..=LID_CATALOG_SIZE).contains(*id)) {
            return Err(SimError::bad("mark_ids", id, format!("catalog ids are 1–{LID_CATALOG_SIZE}")));
        }
        if self.decoys as usize > self.positions.len() {
            return Err(SimError::bad("decoys", self.decoys, "more decoys than occupied positions"));
        }
        check_range("occlusion", self.occlusion, 0.0, 0.95)?;
        if self.occluded_position != 0 && !self.positions.contains(&self.occluded_position) {
            return Err(SimError::bad("occluded_position", self.occluded_position, "not an occupied position"));
        }
        check_range("distance_error_m", self.distance_error_m, 0.0, 0.2)?;
        check_range("bench_distance_m", self.bench_distance_m, 0.3, 2.0)?;
        check_range("camera_height_m", self.camera_height_m, 0.8, 2.0)?;
        check_range("camera_tilt_deg", self.camera_tilt_deg, 0.0, 80.0)?;
        check_range("position_pitch_m", self.position_pitch_m, 0.14, 0.4)?;
        check_range("placement_jitter_m", self.placement_jitter_m, 0.0, 0.01)?;
        check_range("yaw_jitter_deg", self.yaw_jitter_deg, 0.0, 20.0)?;
        check_range("lamp_x_m", self.lamp_x_m, -2.0, 8.0)?;
        check_range("exposure", self.exposure, 0.01, 100.0)?;
        check_range("blur_px", self.blur_px, 0.0, 10.0)?;
        Ok(())
    }

    /// y of position `p` (1–8), metres; P1 is leftmost (+y).
    pub fn position_y(&self, p: u32) -> f64 {
        (4.5 - p as f64) * self.position_pitch_m
    }

    pub(crate) fn scene(&self, seed: u64, frame_index: usize) -> Result<CellScene, SimError> {
        let fseed = frame_seed(seed, CellKind::Labware, frame_index);
        let mut rng = ChaCha8Rng::seed_from_u64(fseed);
        let delta = if self.distance_error_m > 0.0 {
            rng.random_range(-self.distance_error_m..=self.distance_error_m)
        } else {
            0.0
        };
        let row_x = self.bench_distance_m + delta;
        let mut d = SceneDesc { background: [0.25, 0.25, 0.27], ..Default::default() };
        let mut items = Vec::new();

        // Room: floor, far wall, bench.
        let floor = d.add_material(Material::matte([0.30, 0.30, 0.28]).with_texture(TextureDesc::Grain {
            seed: 11,
            texels_u: 64,
            texels_v: 64,
            contrast: 0.15,
        }));
        d.add(Shape::Plane, floor, RigidTransform::identity());
        let wall = d.add_material(Material::matte([0.62, 0.62, 0.58]));
        d.add(
            Shape::Plane,
            wall,
            RigidTransform::from_parts(
                nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
                Vector3::new(row_x + 2.8, 0.0, 0.0),
            ),
        );
        let bench = d.add_material(Material::glossy([0.72, 0.72, 0.70], 0.06, 30.0).with_texture(TextureDesc::Grain {
            seed: 12,
            texels_u: 512,
            texels_v: 128,
            contrast: 0.06,
        }));
        let bench_depth = 0.70;
        d.add(
            Shape::Box { size: [bench_depth, 2.0, 0.04] },
            bench,
            RigidTransform::from_translation(Vector3::new(row_x - 0.25 + bench_depth / 2.0, 0.0, BENCH_TOP_Z - 0.02)),
        );
        let leg = d.add_material(Material::matte([0.2, 0.2, 0.22]));
        for y in [-0.95, 0.95] {
            d.add(
                Shape::Box { size: [0.05, 0.05, BENCH_TOP_Z - 0.04] },
                leg,
                RigidTransform::from_translation(Vector3::new(row_x - 0.2, y, (BENCH_TOP_Z - 0.04) / 2.0)),
            );
        }

        // Holders and placing marks.
        let holder = d.add_material(Material::glossy([0.35, 0.42, 0.55], 0.04, 20.0));
        let flat_white = d.add_material(Material::matte([0.9, 0.9, 0.9]));
        let mark_yaw = -std::f64::consts::FRAC_PI_2; // mark x → world −y (reads left to right)
        let holder_h = 0.008;
        for p in 1..=8u32 {
            let y = self.position_y(p);
            d.add(
                Shape::Box { size: [0.100, 0.140, holder_h] },
                holder,
                RigidTransform::from_translation(Vector3::new(row_x, y, BENCH_TOP_Z + holder_h / 2.0)),
            );
            if self.holder_marks {
                let size = MarkKind::Holder.size();
                let material = if self.flat_marks {
                    flat_white
                } else {
                    d.add_material(
                        Material::glossy([1.0; 3], 0.04, 12.0)
                            .with_texture(TextureDesc::Mark { mark: MarkKind::Holder, id: p }),
                    )
                };
                let pose = pose_xyz_yaw(row_x - 0.09, y, BENCH_TOP_Z + 0.0003, mark_yaw);
                let object = d.add_tagged(
                    Shape::Quad { width: size.width_m, height: size.height_m },
                    material,
                    pose,
                    format!("holder_mark {p}"),
                );
                items.push(mark_item(MarkKind::Holder, p, p, &pose, object, &self.lighting));
            }
        }

        // Which mark goes where.
        let positions = self.positions.clone();
        let mut ids: Vec<u32> = if self.mark_ids.is_empty() {
            let mut all: Vec<u32> = (1..=LID_CATALOG_SIZE).collect();
            all.shuffle(&mut rng);
            all.into_iter().take(positions.len()).collect()
        } else {
            self.mark_ids.clone()
        };
        let mut kinds: Vec<MarkKind> = positions
            .iter()
            .map(|_| match self.mark_style.as_str() {
                "red_white" => MarkKind::LidRedWhite,
                "mixed" if rng.random_bool(0.5) => MarkKind::LidRedWhite,
                _ => MarkKind::Lid,
            })
            .collect();
        let mut slots: Vec<usize> = (0..positions.len()).collect();
        slots.shuffle(&mut rng);
        for &s in slots.iter().take(self.decoys as usize) {
            kinds[s] = MarkKind::Decoy;
            ids[s] = rng.random_range(1..=50);
        }
        let occluded = match self.occluded_position {
            0 if self.occlusion > 0.0 && !positions.is_empty() => positions[rng.random_range(0..positions.len())],
            p => p,
        };

        // Racks, tubes, lids, marks.
        let rack_mat = d.add_material(Material::glossy([0.82, 0.82, 0.80], 0.05, 25.0));
        let tube_mat = d.add_material(Material::glossy([0.78, 0.80, 0.82], 0.08, 60.0));
        let caps = [[0.05, 0.15, 0.60], [0.75, 0.30, 0.03], [0.10, 0.45, 0.12], [0.65, 0.05, 0.05]];
        let cap_mats: Vec<usize> = caps.iter().map(|c| d.add_material(Material::glossy(*c, 0.06, 40.0))).collect();
        let lid_mat = d.add_material(if self.flat_marks {
            Material::matte([0.03, 0.03, 0.03])
        } else {
            Material::glossy([0.86, 0.86, 0.84], 0.05, 25.0)
        });
        let card = d.add_material(Material::matte([0.55, 0.70, 0.85]));
        let (rack_w, rack_l, rack_h) = (0.0855, 0.1278, 0.045);
        for (slot, &p) in positions.iter().enumerate() {
            let jitter = |rng: &mut ChaCha8Rng| {
                if self.placement_jitter_m > 0.0 {
                    rng.random_range(-self.placement_jitter_m..=self.placement_jitter_m)
                } else {
                    0.0
                }
            };
            let (jx, jy) = (jitter(&mut rng), jitter(&mut rng));
            let yaw = if self.yaw_jitter_deg > 0.0 {
                rng.random_range(-self.yaw_jitter_deg..=self.yaw_jitter_deg).to_radians()
            } else {
                0.0
            };
            let base_z = BENCH_TOP_Z + holder_h;
            let rack_pose = pose_xyz_yaw(row_x + jx, self.position_y(p) + jy, base_z, yaw);
            let at = |x: f64, y: f64, z: f64| rack_pose * RigidTransform::from_translation(Vector3::new(x, y, z));
            d.add(Shape::Box { size: [rack_w, rack_l, rack_h] }, rack_mat, at(0.0, 0.0, rack_h / 2.0));
            let cap = cap_mats[rng.random_range(0..cap_mats.len())];
            let (tube_h, proud, cap_h) = (0.070, 0.035, 0.012);
            for ix in [-0.022, 0.022] {
                for iy in [-0.038, 0.0, 0.038] {
                    let z_top = rack_h + proud;
                    d.add(
                        Shape::Cylinder { radius: 0.0085, height: tube_h },
                        tube_mat,
                        at(ix, iy, z_top - tube_h / 2.0),
                    );
                    d.add(Shape::Cylinder { radius: 0.0105, height: cap_h }, cap, at(ix, iy, z_top + cap_h / 2.0));
                }
            }
            let top = base_z + rack_h + proud + cap_h;
            if !self.lids {
                let mut gt = GtObject::new(p, "rack", rack_pose);
                gt.attributes.insert("position".into(), serde_json::json!(format!("P{p}")));
                gt.attributes.insert("lighting".into(), serde_json::json!(self.lighting));
                let mut item = GtItem::new(gt);
                item.points.insert("rack_centre".into(), rack_pose * Point3::new(0.0, 0.0, top - base_z));
                items.push(item);
                continue;
            }
            let lid_t = 0.004;
            d.add(Shape::Box { size: [0.090, 0.132, lid_t] }, lid_mat, at(0.0, 0.0, top - base_z + lid_t / 2.0));
            let kind = kinds[slot];
            let id = ids[slot];
            let size = kind.size();
            let material = if self.flat_marks {
                flat_white
            } else {
                // Marks printed on coarse paper (seed 000 §4.1): weak, broad specular lobe.
                d.add_material(
                    Material::glossy([1.0; 3], 0.04, 10.0).with_texture(TextureDesc::Mark { mark: kind, id }),
                )
            };
            let mark_z = top + lid_t + 0.0003;
            let mark_pose = rack_pose * pose_xyz_yaw(0.0, 0.0, mark_z - base_z, mark_yaw);
            let object = d.add_tagged(
                Shape::Quad { width: size.width_m, height: size.height_m },
                material,
                mark_pose,
                format!("mark {id}"),
            );
            items.push(mark_item(kind, id, p, &mark_pose, object, &self.lighting));
            if p == occluded && self.occlusion > 0.0 {
                // A card lying across the mark from its left edge (mark x), covering `occlusion`
                // of its width, 2 mm above it.
                let cover = self.occlusion * size.width_m;
                let card_pose = mark_pose
                    * RigidTransform::from_translation(Vector3::new(
                        -size.width_m / 2.0 + cover / 2.0 - 0.01,
                        0.0,
                        0.002,
                    ));
                d.add(Shape::Box { size: [cover + 0.02, size.height_m + 0.03, 0.001] }, card, card_pose);
            }
        }

        // Lights.
        d.lights.push(Light::Ambient { irradiance: [0.20, 0.20, 0.21] });
        d.lights.push(Light::Directional {
            direction: Vector3::new(0.25, 0.1, -1.0),
            irradiance: [0.52, 0.52, 0.50],
            shadows: true,
        });
        match self.lighting.as_str() {
            "N_L" => d.lights.push(Light::Area {
                centre: Point3::new(self.lamp_x_m, 0.0, 2.6),
                half_u: Vector3::new(0.0, 0.6, 0.0),
                half_v: Vector3::new(0.15, 0.0, 0.0),
                radiance: [90.0, 90.0, 86.0],
                shadows: true,
            }),
            "sun" => d.lights.push(Light::SunPatch {
                direction: Vector3::new(0.3, -0.7, -0.6),
                irradiance: [2.6, 2.45, 2.2],
                window_centre: Point3::new(row_x + 0.1, 1.6, 1.6),
                window_half_u: Vector3::new(0.5, 0.0, 0.0),
                window_half_v: Vector3::new(0.0, 0.0, 0.45),
            }),
            _ => {}
        }

        let tilt = self.camera_tilt_deg.to_radians();
        let eye = Point3::new(0.0, 0.0, self.camera_height_m);
        let target = eye + Vector3::new(tilt.cos(), 0.0, -tilt.sin());
        let world_from_color = look_at(eye, target, Vector3::z())?;
        let model = if self.depth_model == "ideal" { DepthModel::Ideal } else { DepthModel::kinect_v2() };
        let (color, depth) = kinect_v2_rig(world_from_color, model);
        let sensor = ColorSensor {
            exposure: self.exposure as f32,
            noise: self.noise,
            blur_px: self.blur_px as f32,
            ..ColorSensor::default()
        };
        Ok(CellScene { desc: d, color, sensor, depth: Some(depth), items })
    }
}

/// Ground truth of a printed mark lying on a quad with pose `pose`.
fn mark_item(kind: MarkKind, id: u32, position: u32, pose: &RigidTransform, object: usize, lighting: &str) -> GtItem {
    let size = kind.size();
    let (hw, hh) = (size.width_m / 2.0, size.height_m / 2.0);
    // Clockwise from the printed mark's top-left (texture up = local +y).
    let corners =
        [(-hw, hh), (hw, hh), (hw, -hh), (-hw, -hh)].map(|(x, y)| pose.transform_point(&Point3::new(x, y, 0.0)));
    let mut gt = GtObject::new(id, kind.class(), *pose);
    gt.attributes.insert("position".into(), serde_json::json!(format!("P{position}")));
    gt.attributes.insert("lighting".into(), serde_json::json!(lighting));
    gt.attributes.insert("mark_kind".into(), serde_json::json!(kind));
    let mut item = GtItem::new(gt);
    item.corners = corners.to_vec();
    item.points.insert("mark_centre".into(), pose.transform_point(&Point3::origin()));
    item.surface = Some((object, corners));
    item
}

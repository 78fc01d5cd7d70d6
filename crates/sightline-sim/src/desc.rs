//! Scene description: primitives with poses, materials, lights and cameras (serde; TOML or JSON).
//!
//! Units are metres, radians inside poses, linear reflectances in 0–1. Every primitive lives in its
//! own local frame, placed by `world_from_object` (the world frame of a generated cell is the robot
//! base frame). Local frames:
//!
//! | shape | local frame |
//! | --- | --- |
//! | `plane` | infinite plane z = 0, normal +z |
//! | `quad` | rectangle `width` (x) × `height` (y) centred at the origin, z = 0; texture up = +y |
//! | `box` | centred, edges `size` along x, y, z; texture on the +z face, up = +y |
//! | `cylinder` | axis z, centred, capped, `radius`, `height` |
//! | `disc` | z = 0, `radius` |
//! | `capsule` | axis z, the two sphere centres at z = ±`length`/2 |
//! | `ellipsoid` | centred, semi-axes `radii` |
//! | `prism` | polygon outline (and holes, even–odd) in xy extruded from z = 0 to `thickness` |
//! | `mesh` | triangles as given (STL file or inline), scaled by `scale` |

use serde::{Deserialize, Serialize};
use sightline_geometry::{PinholeCamera, Point3, RigidTransform, Vector3};
use std::path::PathBuf;

/// A whole scene: what is there, how it is lit, who looks at it.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// Named materials, referred to by index from objects.
    #[serde(default)]
    pub materials: Vec<Material>,
    /// The objects.
    #[serde(default)]
    pub objects: Vec<ObjectDesc>,
    /// The lights.
    #[serde(default)]
    pub lights: Vec<Light>,
    /// Radiance seen by rays that hit nothing (linear RGB).
    #[serde(default)]
    pub background: [f32; 3],
}

impl SceneDesc {
    /// Adds a material and returns its index.
    pub fn add_material(&mut self, material: Material) -> usize {
        self.materials.push(material);
        self.materials.len() - 1
    }

    /// Adds an object and returns its index.
    pub fn add(&mut self, shape: Shape, material: usize, world_from_object: RigidTransform) -> usize {
        self.objects.push(ObjectDesc { shape, material, world_from_object, tag: None });
        self.objects.len() - 1
    }

    /// Adds an object with a tag (used by generators to find objects back in the ground truth).
    pub fn add_tagged(
        &mut self,
        shape: Shape,
        material: usize,
        world_from_object: RigidTransform,
        tag: impl Into<String>,
    ) -> usize {
        self.objects.push(ObjectDesc { shape, material, world_from_object, tag: Some(tag.into()) });
        self.objects.len() - 1
    }

    /// Parses a TOML scene description.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// Parses a JSON scene description.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| e.to_string())
    }
}

/// One primitive with its pose and material.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDesc {
    /// The geometry, in its local frame.
    pub shape: Shape,
    /// Index into [`SceneDesc::materials`].
    pub material: usize,
    /// Pose of the local frame in the world.
    pub world_from_object: RigidTransform,
    /// Free label, carried into hits (generators use it for ground truth).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag: Option<String>,
}

/// Geometry of a primitive (see the module table for the local frames).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Infinite plane z = 0.
    Plane,
    /// Finite rectangle, textured.
    Quad {
        /// Extent along x, metres.
        width: f64,
        /// Extent along y, metres.
        height: f64,
    },
    /// Axis-aligned box in its frame.
    Box {
        /// Edge lengths x, y, z, metres.
        size: [f64; 3],
    },
    /// Capped cylinder along z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Height, metres.
        height: f64,
    },
    /// Flat disc in z = 0.
    Disc {
        /// Radius, metres.
        radius: f64,
    },
    /// Capsule along z.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Distance between the two sphere centres, metres.
        length: f64,
    },
    /// Ellipsoid.
    Ellipsoid {
        /// Semi-axes x, y, z, metres.
        radii: [f64; 3],
    },
    /// Extruded polygon with holes (even–odd rule), e.g. a laser-cut sheet or an L-shaped part.
    Prism {
        /// Outer ring, counter-clockwise or not, metres in the local xy plane.
        outline: Vec<[f64; 2]>,
        /// Inner rings (holes).
        #[serde(default)]
        holes: Vec<Vec<[f64; 2]>>,
        /// Extrusion along +z, metres.
        thickness: f64,
    },
    /// Triangle mesh.
    Mesh {
        /// Where the triangles come from.
        source: MeshSource,
        /// Uniform scale applied to the vertices (STL files in millimetres use 0.001).
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// The triangles of a mesh.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeshSource {
    /// A binary or ASCII STL file.
    Stl {
        /// The file.
        path: PathBuf,
    },
    /// Vertices and index triples.
    Inline {
        /// Vertex positions.
        vertices: Vec<[f64; 3]>,
        /// Triangles as vertex index triples (counter-clockwise seen from outside).
        triangles: Vec<[u32; 3]>,
    },
}

/// Surface reflectance.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Diffuse reflectance, linear RGB 0–1 (multiplied by the texture when there is one).
    #[serde(default = "grey")]
    pub albedo: [f32; 3],
    /// Optional texture over the shape's uv.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<TextureDesc>,
    /// Specular reflectance 0–1 (a dielectric print ≈ 0.04–0.1, glossy laminate ≈ 0.15, metal ≈ 0.6).
    #[serde(default)]
    pub specular: f32,
    /// Blinn–Phong exponent: 5 = satin, 50 = glossy, 500 = mirror-like.
    #[serde(default = "default_gloss")]
    pub glossiness: f32,
    /// Near-infrared (830–860 nm) diffuse reflectance seen by the depth sensors; by default the
    /// mean of the albedo. Black plastics that absorb IR have ≈ 0.02–0.05.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ir_albedo: Option<f32>,
}

fn grey() -> [f32; 3] {
    [0.5; 3]
}

fn default_gloss() -> f32 {
    20.0
}

impl Material {
    /// A matte material of one colour.
    pub fn matte(albedo: [f32; 3]) -> Self {
        Self { albedo, texture: None, specular: 0.0, glossiness: default_gloss(), ir_albedo: None }
    }

    /// A material with a specular lobe.
    pub fn glossy(albedo: [f32; 3], specular: f32, glossiness: f32) -> Self {
        Self { albedo, texture: None, specular, glossiness, ir_albedo: None }
    }

    /// The same material with a texture.
    pub fn with_texture(mut self, texture: TextureDesc) -> Self {
        self.texture = Some(texture);
        self
    }

    /// The same material with an explicit IR reflectance.
    pub fn with_ir(mut self, ir_albedo: f32) -> Self {
        self.ir_albedo = Some(ir_albedo);
        self
    }

    /// IR reflectance the depth sensors see.
    pub fn ir(&self) -> f32 {
        self.ir_albedo.unwrap_or((self.albedo[0] + self.albedo[1] + self.albedo[2]) / 3.0)
    }
}

/// An image mapped over a shape's uv (u right, v down, image row 0 at the top).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TextureDesc {
    /// An sRGB image file (PNG or JPEG).
    Image {
        /// The file.
        path: PathBuf,
    },
    /// A printed mark from [`sightline_marks::mark_linear`].
    Mark {
        /// Which family.
        mark: sightline_marks::MarkKind,
        /// Its id.
        id: u32,
    },
    /// A lock cover's front face from [`sightline_marks::lock_cover_linear`], over the outline's
    /// bounding box.
    LockCover {
        /// Which design.
        design: sightline_marks::LockDesign,
    },
    /// A checkerboard.
    Checker {
        /// Squares along u.
        squares_u: u32,
        /// Squares along v.
        squares_v: u32,
        /// First colour, linear RGB.
        a: [f32; 3],
        /// Second colour, linear RGB.
        b: [f32; 3],
    },
    /// Seeded value noise around 1.0 (wood, laminate, paper grain), `contrast` its amplitude.
    Grain {
        /// Pattern seed.
        seed: u64,
        /// Texels along u.
        texels_u: u32,
        /// Texels along v.
        texels_v: u32,
        /// Relative amplitude 0–1.
        contrast: f32,
    },
    /// Linear RGB pixels given in memory (row-major, `width` × `height`).
    Pixels {
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
        /// sRGB 8-bit interleaved RGB bytes.
        srgb: Vec<u8>,
    },
}

/// A light source. Irradiances are linear RGB, in units where 1.0 on a white Lambertian surface
/// facing the light gives radiance 1/π·… scaled so that exposure 1 maps it to full scale.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Light {
    /// Uniform light from everywhere (room inter-reflections); no shadows.
    Ambient {
        /// Irradiance.
        irradiance: [f32; 3],
    },
    /// Parallel light (a distant lamp bank).
    Directional {
        /// Direction the light travels (unit vector after normalization).
        direction: Vector3,
        /// Irradiance on a surface facing the light.
        irradiance: [f32; 3],
        /// Cast shadows.
        #[serde(default = "yes")]
        shadows: bool,
    },
    /// A point lamp with inverse-square fall-off.
    Point {
        /// Position.
        position: Point3,
        /// Irradiance at 1 m facing the lamp.
        intensity: [f32; 3],
        /// Cast shadows.
        #[serde(default = "yes")]
        shadows: bool,
    },
    /// A rectangular emitter, e.g. the glossy ceiling light of seed 000: diffuse light as from its
    /// centre (cosine emission, inverse square), specular reflections show the rectangle itself,
    /// blurred by each material's glossiness.
    Area {
        /// Centre.
        centre: Point3,
        /// Half-extent vector along the first edge.
        half_u: Vector3,
        /// Half-extent vector along the second edge (the emitting side is `half_u × half_v`).
        half_v: Vector3,
        /// Emitted radiance (a bare fluorescent panel is 50–200× the scene's white level).
        radiance: [f32; 3],
        /// Cast shadows (one ray to the centre).
        #[serde(default = "yes")]
        shadows: bool,
    },
    /// Sunlight through a window: parallel light that reaches a point only when the ray towards the
    /// sun passes through the window rectangle, giving a bright patch with sharp edges.
    SunPatch {
        /// Direction the light travels.
        direction: Vector3,
        /// Irradiance on a surface facing the sun.
        irradiance: [f32; 3],
        /// Window centre.
        window_centre: Point3,
        /// Window half-extent along its first edge.
        window_half_u: Vector3,
        /// Window half-extent along its second edge.
        window_half_v: Vector3,
    },
}

fn yes() -> bool {
    true
}

/// A camera placed in the scene.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Intrinsics and distortion.
    pub intrinsics: PinholeCamera,
    /// Pose (x right, y down, z forward).
    pub world_from_camera: RigidTransform,
}

//! A compiled scene and its shading: Lambert diffuse plus an energy-normalized Blinn–Phong lobe
//! with Schlick's Fresnel term, for ambient, directional, point, rectangular-area and
//! window-sunlight sources with hard shadows (one ray per light).
//!
//! Radiance units: a white Lambertian surface under irradiance `E` has radiance `E` (the 1/π is
//! folded into the light units); a camera with exposure 1 maps radiance 1 to full scale. Highlights
//! are not clipped here: the sensor saturates them, which is how glare looks in an 8-bit image.
//!
//! The rectangular lamp's specular term is the reflected ray's view of the rectangle itself: the
//! fraction of a Gaussian lobe of angular width `2/√g` (g = glossiness) that falls on it, times
//! its radiance — a mirror shows the lamp's sharp outline, a satin print a soft bright patch.

use crate::SimError;
use crate::desc::{Light, SceneDesc, TextureDesc};
use crate::noise::normal_cdf;
use crate::texture::Texture;
use crate::trace::{Hit, Tracer};
use sightline_geometry::{Point3, Vector3};
use sightline_marks::{LockDesign, MarkKind, srgb_to_linear_lut};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Offset of secondary-ray origins along the normal, metres.
const SHADOW_EPS: f64 = 2e-5;

#[derive(Debug, Clone)]
pub(crate) struct CMaterial {
    pub albedo: [f32; 3],
    pub texture: Option<Arc<Texture>>,
    pub specular: f32,
    pub glossiness: f32,
    /// Below this n·h the Blinn lobe is < 1e-6 of its peak irradiance and is skipped.
    pub blinn_cut: f64,
    pub ir: f32,
}

#[derive(Debug, Clone)]
enum CLight {
    Directional {
        to_light: Vector3,
        e: [f32; 3],
        shadows: bool,
    },
    Point {
        position: Point3,
        i: [f32; 3],
        shadows: bool,
    },
    Area {
        centre: Point3,
        u: Vector3,
        v: Vector3,
        hu: f64,
        hv: f64,
        normal: Vector3,
        radiance: [f32; 3],
        area: f64,
        shadows: bool,
    },
    Sun {
        to_light: Vector3,
        e: [f32; 3],
        centre: Point3,
        u: Vector3,
        v: Vector3,
        hu: f64,
        hv: f64,
        normal: Vector3,
    },
}

/// A scene ready to render: geometry, materials with their textures, lights.
#[derive(Debug, Clone)]
pub struct CompiledScene {
    pub(crate) tracer: Tracer,
    pub(crate) materials: Vec<CMaterial>,
    pub(crate) object_material: Vec<u32>,
    lights: Vec<CLight>,
    ambient: [f32; 3],
    background: [f32; 3],
}

impl CompiledScene {
    /// Compiles a description (builds BVHs, loads or generates textures).
    pub fn new(desc: &SceneDesc) -> Result<Self, SimError> {
        Self::with_tracer(desc, Tracer::new(desc)?)
    }

    pub(crate) fn with_tracer(desc: &SceneDesc, tracer: Tracer) -> Result<Self, SimError> {
        let mut materials = Vec::with_capacity(desc.materials.len());
        for m in &desc.materials {
            let texture = match &m.texture {
                None => None,
                Some(t) => Some(build_texture(t)?),
            };
            let glossiness = m.glossiness.max(1.0);
            let g = glossiness as f64;
            materials.push(CMaterial {
                albedo: m.albedo,
                texture,
                specular: m.specular.clamp(0.0, 1.0),
                glossiness,
                blinn_cut: (1e-6 * 8.0 / (g + 8.0)).powf(1.0 / g),
                ir: m.ir().clamp(0.0, 1.0),
            });
        }
        let mut ambient = [0.0f32; 3];
        let mut lights = Vec::new();
        let unit = |v: &Vector3, what: &str| {
            v.try_normalize(1e-12).ok_or_else(|| SimError::InvalidScene(format!("{what} has zero length")))
        };
        for light in &desc.lights {
            match light {
                Light::Ambient { irradiance } => {
                    for c in 0..3 {
                        ambient[c] += irradiance[c];
                    }
                }
                Light::Directional { direction, irradiance, shadows } => lights.push(CLight::Directional {
                    to_light: -unit(direction, "light direction")?,
                    e: *irradiance,
                    shadows: *shadows,
                }),
                Light::Point { position, intensity, shadows } => {
                    lights.push(CLight::Point { position: *position, i: *intensity, shadows: *shadows })
                }
                Light::Area { centre, half_u, half_v, radiance, shadows } => {
                    let normal = unit(&half_u.cross(half_v), "area light")?;
                    lights.push(CLight::Area {
                        centre: *centre,
                        u: unit(half_u, "area light half_u")?,
                        v: unit(half_v, "area light half_v")?,
                        hu: half_u.norm(),
                        hv: half_v.norm(),
                        normal,
                        radiance: *radiance,
                        area: 4.0 * half_u.norm() * half_v.norm(),
                        shadows: *shadows,
                    })
                }
                Light::SunPatch { direction, irradiance, window_centre, window_half_u, window_half_v } => {
                    lights.push(CLight::Sun {
                        to_light: -unit(direction, "sun direction")?,
                        e: *irradiance,
                        centre: *window_centre,
                        u: unit(window_half_u, "window half_u")?,
                        v: unit(window_half_v, "window half_v")?,
                        hu: window_half_u.norm(),
                        hv: window_half_v.norm(),
                        normal: unit(&window_half_u.cross(window_half_v), "window")?,
                    })
                }
            }
        }
        let object_material = desc.objects.iter().map(|o| o.material as u32).collect();
        Ok(Self { tracer, materials, object_material, lights, ambient, background: desc.background })
    }

    /// Material of the object a hit belongs to.
    pub(crate) fn material_of(&self, hit: &Hit) -> &CMaterial {
        &self.materials[self.object_material[hit.object as usize] as usize]
    }

    /// Radiance seen along `dir` (unit) from `origin`; `pixel_angle` is the pixel's angular size,
    /// radians, for texture filtering. Returns the background when nothing is hit.
    pub(crate) fn radiance(&self, origin: &Point3, dir: &Vector3, pixel_angle: f64) -> [f32; 3] {
        match self.tracer.intersect(origin, dir, f64::INFINITY) {
            Some(hit) => self.shade(&hit, dir, pixel_angle),
            None => self.background,
        }
    }

    fn shade(&self, hit: &Hit, dir: &Vector3, pixel_angle: f64) -> [f32; 3] {
        let m = self.material_of(hit);
        let n = hit.normal;
        let view = -dir;
        let cos_v = n.dot(&view).max(1e-4);
        let mut albedo = m.albedo;
        if let Some(tex) = &m.texture {
            // Footprint of the pixel on the surface (geometric mean of the two axes), in texels.
            let footprint = hit.t * pixel_angle / cos_v.sqrt();
            let (tw, th) = tex.size();
            let density = (tw as f64 / hit.uv_extent[0].max(1e-9)).max(th as f64 / hit.uv_extent[1].max(1e-9));
            let s = tex.sample(hit.uv[0], hit.uv[1], footprint * density);
            for c in 0..3 {
                albedo[c] *= s[c];
            }
        }
        let mut diffuse = self.ambient;
        let mut spec = [0.0f32; 3];
        let ks = m.specular;
        let g = m.glossiness as f64;
        let origin = hit.point + n * SHADOW_EPS;
        let fresnel = |cos: f64| -> f32 {
            if ks <= 0.0 {
                return 0.0;
            }
            (ks as f64 + (1.0 - ks as f64) * (1.0 - cos).clamp(0.0, 1.0).powi(5)) as f32
        };
        let blinn = |to_light: &Vector3| -> f64 {
            let h = (to_light + view).try_normalize(1e-12).unwrap_or(n);
            let ndh = n.dot(&h);
            if ndh <= m.blinn_cut { 0.0 } else { (g + 8.0) / 8.0 * ndh.powf(g) }
        };
        let add = |acc: &mut [f32; 3], e: &[f32; 3], k: f64| {
            for c in 0..3 {
                acc[c] += e[c] * k as f32;
            }
        };
        for light in &self.lights {
            match light {
                CLight::Directional { to_light, e, shadows } => {
                    let ndl = n.dot(to_light);
                    if ndl <= 0.0 || (*shadows && self.tracer.occluded(&origin, to_light, f64::INFINITY)) {
                        continue;
                    }
                    add(&mut diffuse, e, ndl);
                    if ks > 0.0 {
                        add(&mut spec, e, ndl * blinn(to_light) * fresnel(cos_v) as f64);
                    }
                }
                CLight::Point { position, i, shadows } => {
                    let to = position - hit.point;
                    let r2 = to.norm_squared();
                    let r = r2.sqrt();
                    let l = to / r;
                    let ndl = n.dot(&l);
                    if ndl <= 0.0 || (*shadows && self.tracer.occluded(&origin, &l, r)) {
                        continue;
                    }
                    add(&mut diffuse, i, ndl / r2);
                    if ks > 0.0 {
                        add(&mut spec, i, ndl / r2 * blinn(&l) * fresnel(cos_v) as f64);
                    }
                }
                CLight::Area { centre, u, v, hu, hv, normal, radiance, area, shadows } => {
                    let to = centre - hit.point;
                    let r2 = to.norm_squared();
                    let r = r2.sqrt();
                    let l = to / r;
                    let ndl = n.dot(&l);
                    let cos_lamp = -normal.dot(&l);
                    let visible = ndl > 0.0 && cos_lamp > 0.0;
                    let lit = visible && !(*shadows && self.tracer.occluded(&origin, &l, r));
                    if lit {
                        add(&mut diffuse, radiance, area * ndl * cos_lamp / (std::f64::consts::PI * r2));
                    }
                    if ks > 0.0 && (lit || !*shadows) {
                        // Reflected ray against the lamp rectangle, blurred by the lobe width.
                        let refl = 2.0 * n.dot(&view) * n - view;
                        let denom = refl.dot(normal);
                        if denom < -1e-9 {
                            let s = (centre - hit.point).dot(normal) / denom;
                            if s > 0.0 {
                                let q = hit.point + refl * s - centre;
                                let (a, b) = (q.dot(u), q.dot(v));
                                let sigma = (s * 2.0 / g.sqrt()).max(1e-6);
                                // Beyond 5 σ outside the rectangle the lobe covers < 3e-7 of it
                                // (the erf approximation's own error): skip the four erf calls.
                                if a.abs() - hu > 5.0 * sigma || b.abs() - hv > 5.0 * sigma {
                                    continue;
                                }
                                let cover = |x: f64, h: f64| normal_cdf((h - x) / sigma) - normal_cdf((-h - x) / sigma);
                                let k = cover(a, *hu) * cover(b, *hv) * fresnel(cos_v) as f64;
                                add(&mut spec, radiance, k);
                            }
                        }
                    }
                }
                CLight::Sun { to_light, e, centre, u, v, hu, hv, normal } => {
                    let ndl = n.dot(to_light);
                    if ndl <= 0.0 {
                        continue;
                    }
                    let denom = to_light.dot(normal);
                    if denom.abs() < 1e-12 {
                        continue;
                    }
                    let s = (centre - hit.point).dot(normal) / denom;
                    if s <= 0.0 {
                        continue;
                    }
                    let q = hit.point + to_light * s - centre;
                    if q.dot(u).abs() > *hu || q.dot(v).abs() > *hv || self.tracer.occluded(&origin, to_light, s) {
                        continue;
                    }
                    add(&mut diffuse, e, ndl);
                    if ks > 0.0 {
                        add(&mut spec, e, ndl * blinn(to_light) * fresnel(cos_v) as f64);
                    }
                }
            }
        }
        let kd = 1.0 - ks;
        [0, 1, 2].map(|c| albedo[c] * diffuse[c] * kd + spec[c])
    }
}

/// Undistorted normalized coordinates of every pixel of a camera, computed once per camera model
/// (the iterative undistortion dominated the per-pixel cost) and shared between frames.
pub(crate) fn ray_table(intr: &sightline_geometry::PinholeCamera) -> Arc<Vec<[f64; 2]>> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Key = [u64; 11];
    type Cache = Mutex<HashMap<Key, Arc<Vec<[f64; 2]>>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let d = intr.distortion;
    let key: Key = [
        intr.width as u64,
        intr.height as u64,
        intr.fx.to_bits(),
        intr.fy.to_bits(),
        intr.cx.to_bits(),
        intr.cy.to_bits(),
        d.k1.to_bits(),
        d.k2.to_bits(),
        d.p1.to_bits(),
        d.p2.to_bits(),
        d.k3.to_bits(),
    ];
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(t) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
        return t;
    }
    use rayon::prelude::*;
    let w = intr.width as usize;
    let table: Vec<[f64; 2]> = (0..intr.pixel_count())
        .into_par_iter()
        .map(|i| {
            let (x, y) = intr.normalized(&sightline_geometry::Pixel::new((i % w) as f64, (i / w) as f64));
            [x, y]
        })
        .collect();
    let table = Arc::new(table);
    if let Ok(mut m) = cache.lock() {
        if m.len() > 16 {
            m.clear();
        }
        m.insert(key, table.clone());
    }
    table
}

/// Mark and lock-cover textures are rasterized once per process at these resolutions and
/// shared. Covers are seen closer (the arm camera at 0.3 m resolves 10.5 px/mm, §VI's 23° lens
/// at 1280 px), so they get more texels.
const MARK_TEXTURE_PX_PER_MM: f64 = 5.0;
const LOCK_TEXTURE_PX_PER_MM: f64 = 12.0;

/// Artwork rasterized once per process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Artwork {
    Mark(MarkKind, u32),
    Lock(LockDesign),
}

/// The artwork as a shared texture (rasterized once per process).
fn artwork_texture(artwork: Artwork) -> Arc<Texture> {
    type Cache = Mutex<HashMap<Artwork, Arc<Texture>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(t) = cache.lock().ok().and_then(|map| map.get(&artwork).cloned()) {
        return t;
    }
    let (w, h, lin) = match artwork {
        Artwork::Mark(kind, id) => sightline_marks::mark_linear(kind, id, MARK_TEXTURE_PX_PER_MM),
        Artwork::Lock(design) => sightline_marks::lock_cover_linear(design, LOCK_TEXTURE_PX_PER_MM),
    };
    let texture = Arc::new(Texture::from_linear(w, h, lin));
    if let Ok(mut map) = cache.lock() {
        map.insert(artwork, texture.clone());
    }
    texture
}

fn build_texture(desc: &TextureDesc) -> Result<Arc<Texture>, SimError> {
    Ok(match desc {
        TextureDesc::Image { path } => {
            let image = image::open(path).map_err(|e| SimError::Parse { path: path.clone(), reason: e.to_string() })?;
            Arc::new(Texture::from_srgb(&image.to_rgb8()))
        }
        TextureDesc::Mark { mark, id } => artwork_texture(Artwork::Mark(*mark, *id)),
        TextureDesc::LockCover { design } => artwork_texture(Artwork::Lock(*design)),
        TextureDesc::Checker { squares_u, squares_v, a, b } => {
            let per = 8usize;
            let (w, h) = (*squares_u as usize * per, *squares_v as usize * per);
            if w == 0 || h == 0 {
                return Err(SimError::InvalidScene("checker texture with zero squares".to_string()));
            }
            let texels =
                (0..w * h).map(|i| if ((i % w) / per + (i / w) / per).is_multiple_of(2) { *a } else { *b }).collect();
            Arc::new(Texture::from_linear(w, h, texels))
        }
        TextureDesc::Grain { seed, texels_u, texels_v, contrast } => {
            let (w, h) = (*texels_u as usize, *texels_v as usize);
            if w == 0 || h == 0 {
                return Err(SimError::InvalidScene("grain texture with zero texels".to_string()));
            }
            cached_grain(*seed, w, h, *contrast)
        }
        TextureDesc::Pixels { width, height, srgb } => {
            let (w, h) = (*width as usize, *height as usize);
            if srgb.len() != w * h * 3 || w == 0 {
                return Err(SimError::InvalidScene(format!(
                    "pixel texture {w}x{h} needs {} bytes, got {}",
                    w * h * 3,
                    srgb.len()
                )));
            }
            let lut = srgb_to_linear_lut();
            let texels =
                srgb.chunks_exact(3).map(|p| [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]]).collect();
            Arc::new(Texture::from_linear(w, h, texels))
        }
    })
}

/// Grain textures are the same for every frame of a cell: built once per process and shared.
fn cached_grain(seed: u64, w: usize, h: usize, contrast: f32) -> Arc<Texture> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Cache = Mutex<HashMap<(u64, usize, usize, u32), Arc<Texture>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (seed, w, h, contrast.to_bits());
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(t) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
        return t;
    }
    let texture = Arc::new(grain_texture(seed, w, h, contrast));
    if let Ok(mut m) = cache.lock() {
        if m.len() > 64 {
            m.clear();
        }
        m.insert(key, texture.clone());
    }
    texture
}

/// Two octaves of smoothed value noise around 1.0.
fn grain_texture(seed: u64, w: usize, h: usize, contrast: f32) -> Texture {
    use rand::Rng;
    let mut rng = crate::noise::rng(seed, crate::noise::Stream::Scene, 0x0067_7261_696e);
    let raw: Vec<f32> = (0..w * h).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect();
    let at = |x: isize, y: isize| raw[(y.rem_euclid(h as isize) as usize) * w + x.rem_euclid(w as isize) as usize];
    let mut texels = Vec::with_capacity(w * h);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let fine = at(x, y);
            let coarse = (at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1) + at(x, y)) / 5.0;
            let v = 1.0 + contrast * (0.4 * fine + 0.6 * coarse * 1.6);
            texels.push([v.max(0.0); 3]);
        }
    }
    Texture::from_linear(w, h, texels)
}

//! The CPU ray caster: each camera renders in its own frame through its own lens.
//!
//! A [`RayTable`] holds, per pixel, the undistorted normalised ray `camera.normalized(pixel)`
//! (pixels where undistortion fails are invalid and never rendered), computed once per camera.
//! Rays are cast as `d = R (x, y, 1)`, so the hit parameter is the depth along the optical axis.
//! For speed the image is cut into 16x16 tiles; each tile's rays lie in a cone, and per frame
//! only the objects whose bounding spheres meet the cone are tested for the tile's pixels.
//! Rendering is parallel over rows (rayon) and deterministic.

use crate::scene::{ObjectClass, RayOrigin, Scene, SurfaceCache};
use nalgebra::{Point2, Point3, Vector3};
use rayon::prelude::*;
use rdh_core::{PinholeCamera, Pose};

/// Tile side in pixels.
const TILE: usize = 16;

/// Object id of pixels that see nothing (or have no valid ray).
pub const NO_OBJECT: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct TileCone {
    axis: Vector3<f64>,
    cos_half: f64,
    sin_half: f64,
    /// Bounds (x_min, x_max, y_min, y_max) of the tile's normalised rays, widened by about
    /// two pixels like the cone.
    rect: [f64; 4],
}

/// Per-pixel rays of one camera and the cones of its tiles.
#[derive(Debug, Clone)]
pub struct RayTable {
    /// The camera.
    pub camera: PinholeCamera,
    rays: Vec<Option<[f64; 2]>>,
    tiles: Vec<TileCone>,
    tiles_x: usize,
}

impl RayTable {
    /// Build the table: one undistortion per pixel.
    pub fn new(camera: &PinholeCamera) -> RayTable {
        let (w, h) = (camera.width, camera.height);
        let rays: Vec<Option<[f64; 2]>> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let px = Point2::new((i % w) as f64, (i / w) as f64);
                camera
                    .normalized(&px)
                    .filter(|n| n.x.is_finite() && n.y.is_finite())
                    .map(|n| [n.x, n.y])
            })
            .collect();
        let tiles_x = w.div_ceil(TILE);
        let tiles_y = h.div_ceil(TILE);
        // Angular margin: about two pixels, so a ray through any point of a tile's pixels (not
        // only their centres) stays inside the cone.
        let margin = 2.0 / camera.fx.min(camera.fy);
        let tiles = (0..tiles_x * tiles_y)
            .map(|t| {
                let (tx, ty) = (t % tiles_x, t / tiles_x);
                let mut sum = Vector3::zeros();
                let mut dirs = Vec::with_capacity(TILE * TILE);
                let mut rect = [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ];
                // Largest change of the normalised ray between neighbouring pixels: the lens
                // can stretch a pixel's footprint well beyond 1 / f.
                let mut step = 1.0 / camera.fx.min(camera.fy);
                for y in ty * TILE..((ty + 1) * TILE).min(h) {
                    for x in tx * TILE..((tx + 1) * TILE).min(w) {
                        if let Some([a, b]) = rays[y * w + x] {
                            let d = Vector3::new(a, b, 1.0).normalize();
                            sum += d;
                            dirs.push(d);
                            rect = [
                                rect[0].min(a),
                                rect[1].max(a),
                                rect[2].min(b),
                                rect[3].max(b),
                            ];
                            for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                                if let Some(Some([c, e])) =
                                    (nx < w && ny < h).then(|| rays[ny * w + nx])
                                {
                                    step = step.max((c - a).abs()).max((e - b).abs());
                                }
                            }
                        }
                    }
                }
                if dirs.is_empty() {
                    return TileCone {
                        axis: Vector3::z(),
                        cos_half: 2.0,
                        sin_half: 0.0,
                        rect,
                    };
                }
                let pad = 2.0 * step;
                let rect = [rect[0] - pad, rect[1] + pad, rect[2] - pad, rect[3] + pad];
                let axis = sum.normalize();
                // acos is decreasing: the widest ray is the one of least cosine, one acos.
                let min_cos = dirs
                    .iter()
                    .map(|d| d.dot(&axis).clamp(-1.0, 1.0))
                    .fold(f64::INFINITY, f64::min);
                let max_angle = min_cos.acos().max(0.0) + margin;
                TileCone {
                    axis,
                    cos_half: max_angle.cos(),
                    sin_half: max_angle.sin(),
                    rect,
                }
            })
            .collect();
        RayTable {
            camera: *camera,
            rays,
            tiles,
            tiles_x,
        }
    }

    /// The normalised ray (x, y) of pixel (x, y); `None` where undistortion failed.
    pub fn ray(&self, x: usize, y: usize) -> Option<[f64; 2]> {
        self.rays[y * self.camera.width + x]
    }

    /// Share of pixels with a valid ray.
    pub fn valid_share(&self) -> f64 {
        self.rays.iter().filter(|r| r.is_some()).count() as f64 / self.rays.len().max(1) as f64
    }

    /// Object candidates per tile for a camera at `world_from_cam`.
    pub fn candidates(&self, scene: &Scene, world_from_cam: &Pose) -> TileCandidates {
        let cam_from_world = world_from_cam.inverse();
        let mut always = Vec::new();
        let mut bounded = Vec::new();
        for (i, o) in scene.objects.iter().enumerate() {
            match o.shape.bounds() {
                None => always.push(i as u32),
                Some((c, r)) => {
                    let c = cam_from_world * c;
                    let dist = c.coords.norm();
                    let hull = o
                        .shape
                        .hull_corners()
                        .and_then(|corners| projected_rect(&corners.map(|p| cam_from_world * p)));
                    bounded.push((i as u32, c.coords, dist, r, hull));
                }
            }
        }
        let lists = self
            .tiles
            .iter()
            .map(|tile| {
                let mut list = always.clone();
                for &(i, c, dist, r, hull) in &bounded {
                    if tile.cos_half > 1.0 {
                        break;
                    }
                    // Every ray into the shape passes through its hull's projection.
                    if let Some([x0, x1, y0, y1]) = hull {
                        let t = &tile.rect;
                        if t[1] < x0 || t[0] > x1 || t[3] < y0 || t[2] > y1 {
                            continue;
                        }
                    }
                    if dist <= r {
                        list.push(i);
                        continue;
                    }
                    // Sphere of angular radius beta meets the cone of half angle theta when the
                    // angle alpha between axis and centre is below theta + beta.
                    let sin_b = r / dist;
                    let cos_b = (1.0 - sin_b * sin_b).sqrt();
                    let cos_sum = tile.cos_half * cos_b - tile.sin_half * sin_b;
                    // theta + beta >= pi/2 with the centre in front, or the sum past pi: test
                    // directly with the cosine, valid while theta + beta < pi.
                    let cos_alpha = tile.axis.dot(&c) / dist;
                    let sum_angle_large = tile.sin_half * cos_b + tile.cos_half * sin_b < 0.0;
                    if sum_angle_large || cos_alpha >= cos_sum {
                        list.push(i);
                    }
                }
                list
            })
            .collect();
        TileCandidates {
            lists,
            tiles_x: self.tiles_x,
        }
    }

    /// Render the scene from `world_from_cam`.
    pub fn render(&self, scene: &Scene, world_from_cam: &Pose, what: Channels) -> CameraRender {
        let (w, h) = (self.camera.width, self.camera.height);
        let candidates = self.candidates(scene, world_from_cam);
        let origin = scene.ray_origin(&Point3::from(world_from_cam.translation.vector));
        let rot = world_from_cam.rotation.to_rotation_matrix();
        let mut pixels = vec![PixelSample::EMPTY; w * h];
        pixels.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let mut hint = None;
            let mut cache = SurfaceCache::default();
            for (x, out) in row.iter_mut().enumerate() {
                let Some([a, b]) = self.rays[y * w + x] else {
                    continue;
                };
                let d = rot * Vector3::new(a, b, 1.0);
                let list = candidates.at(x, y);
                *out = shade(scene, &origin, &d, list, &mut hint, &mut cache, what);
            }
        });
        CameraRender {
            width: w,
            height: h,
            pixels,
        }
    }

    /// [`RayTable::render`], anti-aliased: every pixel whose 8-neighbourhood sees more than one
    /// object (the silhouettes, and the holes of a hollow board) is sampled on a regular
    /// `k` x `k` grid over its footprint, through the lens (each sub-pixel ray undistorted), and
    /// its colour, temperature and IR intensity are the means over the samples (a box filter,
    /// as a sensor pixel integrates its area). Geometry (depth, object, patch) stays the
    /// pixel-centre sample's. `k <= 1` is the plain render.
    pub fn render_antialiased(
        &self,
        scene: &Scene,
        world_from_cam: &Pose,
        what: Channels,
        k: usize,
    ) -> CameraRender {
        let mut render = self.render(scene, world_from_cam, what);
        if k <= 1 {
            return render;
        }
        let (w, h) = (self.camera.width, self.camera.height);
        let edge = |x: usize, y: usize| -> bool {
            let id = render.at(x, y).object;
            (y.saturating_sub(1)..(y + 2).min(h)).any(|v| {
                (x.saturating_sub(1)..(x + 2).min(w)).any(|u| render.at(u, v).object != id)
            })
        };
        let flags: Vec<bool> = (0..w * h)
            .into_par_iter()
            .map(|i| self.rays[i].is_some() && edge(i % w, i / w))
            .collect();
        let candidates = self.candidates(scene, world_from_cam);
        let origin = scene.ray_origin(&Point3::from(world_from_cam.translation.vector));
        let rot = world_from_cam.rotation.to_rotation_matrix();
        let step = 1.0 / k as f64;
        render
            .pixels
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(y, row)| {
                let mut hint = None;
                let mut cache = SurfaceCache::default();
                for (x, out) in row.iter_mut().enumerate() {
                    if !flags[y * w + x] {
                        continue;
                    }
                    let (mut colour, mut temperature, mut ir, mut n) = ([0.0f64; 3], 0.0, 0.0, 0);
                    for j in 0..k {
                        for i in 0..k {
                            let px = Point2::new(
                                x as f64 - 0.5 + (i as f64 + 0.5) * step,
                                y as f64 - 0.5 + (j as f64 + 0.5) * step,
                            );
                            let Some(r) = self
                                .camera
                                .normalized(&px)
                                .filter(|r| r.x.is_finite() && r.y.is_finite())
                            else {
                                continue;
                            };
                            let d = rot * Vector3::new(r.x, r.y, 1.0);
                            let list = candidates.at(x, y);
                            let s = shade(scene, &origin, &d, list, &mut hint, &mut cache, what);
                            for (c, v) in colour.iter_mut().zip(s.colour) {
                                *c += v as f64;
                            }
                            temperature += s.temperature as f64;
                            ir += s.ir as f64;
                            n += 1;
                        }
                    }
                    if n > 0 {
                        let n = n as f64;
                        out.colour = colour.map(|c| (c / n) as f32);
                        out.temperature = (temperature / n) as f32;
                        out.ir = (ir / n) as f32;
                    }
                }
            });
        render
    }
}

/// Bounds (x_min, x_max, y_min, y_max) in normalised image coordinates of the projection of
/// a convex hull given by its corners in the camera frame, widened far beyond the rounding of
/// the ray tests; `None` unless every corner lies in front of the camera (a hull reaching
/// behind the camera has no bounded projection).
fn projected_rect(corners: &[Point3<f64>; 8]) -> Option<[f64; 4]> {
    let mut rect = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in corners {
        if p.z.is_nan() || p.z <= 1e-3 {
            return None;
        }
        let (a, b) = (p.x / p.z, p.y / p.z);
        rect = [
            rect[0].min(a),
            rect[1].max(a),
            rect[2].min(b),
            rect[3].max(b),
        ];
    }
    let pad = 1e-6 * (1.0 + rect.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    rect.iter()
        .all(|v| v.is_finite())
        .then(|| [rect[0] - pad, rect[1] + pad, rect[2] - pad, rect[3] + pad])
}

/// The sample of one ray (`valid_ray` set; [`PixelSample::EMPTY`] appearance when it hits
/// nothing).
fn shade(
    scene: &Scene,
    origin: &RayOrigin,
    d: &Vector3<f64>,
    list: &[u32],
    hint: &mut Option<u32>,
    cache: &mut SurfaceCache,
    what: Channels,
) -> PixelSample {
    let Some((id, hit)) = scene.trace_from(origin, d, list, f64::INFINITY, *hint) else {
        return PixelSample {
            valid_ray: true,
            ..PixelSample::EMPTY
        };
    };
    *hint = Some(id);
    let object = &scene.objects[id as usize];
    let s = scene.surface_cached(id, &hit, d, what, cache);
    let dn = d.norm();
    let cos = (-hit.normal.dot(d) / dn).clamp(0.0, 1.0) as f32;
    PixelSample {
        z: hit.t as f32,
        object: id,
        person: match object.class {
            ObjectClass::Person { id } => id,
            _ => 0,
        },
        patch: s.patch,
        face: hit.face,
        uv: [hit.u as f32, hit.v as f32],
        colour: if what.colour { s.colour } else { [0.0; 3] },
        temperature: if what.thermal {
            s.temperature as f32
        } else {
            0.0
        },
        ir: if what.ir {
            s.albedo_luma * object.material.ir_gain * cos / (hit.t * dn).powi(2) as f32
        } else {
            0.0
        },
        cos_incidence: cos,
        valid_ray: true,
    }
}

/// Which appearance channels a render computes (geometry is always computed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channels {
    /// Shaded colour.
    pub colour: bool,
    /// Temperature.
    pub thermal: bool,
    /// Active-IR intensity (Kinect IR image).
    pub ir: bool,
}

impl Channels {
    /// Everything.
    pub const ALL: Channels = Channels {
        colour: true,
        thermal: true,
        ir: true,
    };
    /// Colour only.
    pub const COLOUR: Channels = Channels {
        colour: true,
        thermal: false,
        ir: false,
    };
    /// Temperature only.
    pub const THERMAL: Channels = Channels {
        colour: false,
        thermal: true,
        ir: false,
    };
}

/// Per-tile object lists of one camera pose.
#[derive(Debug, Clone)]
pub struct TileCandidates {
    lists: Vec<Vec<u32>>,
    tiles_x: usize,
}

impl TileCandidates {
    /// Mean number of candidate objects per tile (a measure of the culling's effect).
    pub fn mean_len(&self) -> f64 {
        self.lists.iter().map(Vec::len).sum::<usize>() as f64 / self.lists.len().max(1) as f64
    }

    /// The candidate objects of the tile holding pixel (x, y).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> &[u32] {
        &self.lists[(y / TILE) * self.tiles_x + x / TILE]
    }
}

/// What one pixel sees, before any sensor effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelSample {
    /// Depth along the optical axis, metres (0 = nothing seen).
    pub z: f32,
    /// Object index in the scene ([`NO_OBJECT`] = none).
    pub object: u32,
    /// Person id (1-based) or 0.
    pub person: u8,
    /// Texture patch id.
    pub patch: u32,
    /// Face of the object (see [`crate::scene::Hit::face`]).
    pub face: u8,
    /// Surface coordinates (u, v) in metres on that face: an intrinsic parametrisation of the
    /// surface, independent of any camera.
    pub uv: [f32; 2],
    /// Shaded colour, 0..1.
    pub colour: [f32; 3],
    /// Temperature, °C.
    pub temperature: f32,
    /// Active IR intensity (albedo · cos / range²).
    pub ir: f32,
    /// Cosine of the incidence angle.
    pub cos_incidence: f32,
    /// The pixel has a valid ray (undistortion succeeded).
    pub valid_ray: bool,
}

impl PixelSample {
    /// A pixel that sees nothing.
    pub const EMPTY: PixelSample = PixelSample {
        z: 0.0,
        object: NO_OBJECT,
        person: 0,
        patch: 0,
        face: 0,
        uv: [0.0; 2],
        colour: [0.0; 3],
        temperature: 0.0,
        ir: 0.0,
        cos_incidence: 0.0,
        valid_ray: false,
    };
}

/// A noise-free render of one camera.
#[derive(Debug, Clone)]
pub struct CameraRender {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major samples.
    pub pixels: Vec<PixelSample>,
}

impl CameraRender {
    /// The sample at (x, y).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> &PixelSample {
        &self.pixels[y * self.width + x]
    }

    /// Share of pixels that see a person.
    pub fn person_share(&self) -> f64 {
        self.pixels.iter().filter(|p| p.person > 0).count() as f64 / self.pixels.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Object, Shape};
    use crate::texture::Texture;
    use rdh_core::Distortion;

    #[test]
    fn culled_render_equals_brute_force() {
        let cam = PinholeCamera::new(
            96,
            80,
            [70.0, 70.5, 47.3, 39.6],
            Distortion::from_array([-0.06, 1.14, 0.0, 0.0, 0.0]),
        );
        let table = RayTable::new(&cam);
        let mut scene = Scene::new(Vec::new(), Vec::new(), 1.0);
        let mat = Material::new(Texture::plain([0.5; 3]), 22.0);
        scene.push(Object {
            shape: Shape::Room {
                min: Point3::new(-3.0, -3.0, -1.0),
                max: Point3::new(3.0, 3.0, 6.0),
            },
            material: mat,
            class: ObjectClass::Static,
        });
        for k in 0..30 {
            let a = k as f64 * 0.7;
            scene.push(Object {
                shape: Shape::Sphere {
                    center: Point3::new(
                        1.5 * a.sin(),
                        1.2 * (1.3 * a).cos(),
                        2.0 + (k % 5) as f64 * 0.6,
                    ),
                    radius: 0.05 + 0.03 * (k % 4) as f64,
                },
                material: mat,
                class: ObjectClass::Person { id: 1 },
            });
        }
        let pose = Pose::identity();
        let r = table.render(&scene, &pose, Channels::COLOUR);
        let mut persons = 0;
        for y in 0..cam.height {
            for x in 0..cam.width {
                let [a, b] = table.ray(x, y).unwrap();
                let d = Vector3::new(a, b, 1.0);
                let (id, hit) = scene
                    .trace_all(&Point3::origin(), &d, f64::INFINITY)
                    .unwrap();
                let p = r.at(x, y);
                assert_eq!(p.object, id, "pixel {x},{y}");
                assert!((p.z as f64 - hit.t).abs() < 1e-5);
                persons += usize::from(p.person > 0);
            }
        }
        assert!(persons > 50, "{persons}");
    }
}

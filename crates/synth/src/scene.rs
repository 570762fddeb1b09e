//! The scene: analytic primitives with materials, and ray intersection.
//!
//! Rays are `o + t d` with `d` not necessarily unit: cameras cast `d = R (x, y, 1)` so that `t`
//! is the depth along the optical axis. Every shape reports the nearest hit with `t > T_MIN`, its
//! normal (unit, facing against the ray), surface coordinates (u, v) in metres in the shape's own
//! frame (so textures move rigidly with a body part) and a face index. Rays start outside every
//! closed shape except the room, which is hit from the inside.

use crate::render::Channels;
use crate::texture::{value_noise_cached, NoiseCache, TexCache, Texture};
use nalgebra::{Isometry3, Point3, Vector3};

/// Smallest accepted ray parameter (metres along the optical axis for camera rays).
pub const T_MIN: f64 = 1e-4;

/// A ray–surface intersection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter.
    pub t: f64,
    /// Unit normal, facing the ray's origin, world frame.
    pub normal: Vector3<f64>,
    /// Surface coordinate, metres.
    pub u: f64,
    /// Surface coordinate, metres.
    pub v: f64,
    /// Face of the shape (boxes: 0..6; others 0).
    pub face: u8,
}

/// The heated hollow chessboard of the calibration sets (paper §1.1): a steel plate with square
/// holes. Board frame: origin at the first inner corner, x along the `squares_x` direction, y along
/// the `squares_y` direction, z into the board (away from a camera that sees the front), so inner
/// corner (i, j) is at (i s, j s, 0) as OpenCV numbers object points.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardSpec {
    /// Squares along x (7 in the paper).
    pub squares_x: usize,
    /// Squares along y (4 in the paper).
    pub squares_y: usize,
    /// Side of a square, metres (0.03).
    pub square: f64,
    /// Steel border around the pattern, metres.
    pub margin: f64,
    /// Distance of the black paper (and heater) behind the plate, metres.
    pub paper_gap: f64,
}

impl Default for BoardSpec {
    fn default() -> Self {
        BoardSpec {
            squares_x: 7,
            squares_y: 4,
            square: 0.03,
            margin: 0.025,
            paper_gap: 0.004,
        }
    }
}

impl BoardSpec {
    /// Inner corners along x and y ((6, 3) for the paper's board).
    pub fn inner_corners(&self) -> (usize, usize) {
        (self.squares_x - 1, self.squares_y - 1)
    }

    /// Inner corner positions in the board frame, row by row (x fastest), OpenCV's order.
    pub fn corner_points(&self) -> Vec<Point3<f64>> {
        let (nx, ny) = self.inner_corners();
        (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| Point3::new(i as f64 * self.square, j as f64 * self.square, 0.0))
            .collect()
    }

    /// The pattern's extent in the board frame: (x_min, y_min, x_max, y_max).
    pub fn pattern_rect(&self) -> (f64, f64, f64, f64) {
        let s = self.square;
        (
            -s,
            -s,
            (self.squares_x as f64 - 1.0) * s,
            (self.squares_y as f64 - 1.0) * s,
        )
    }

    /// The plate's extent (pattern plus margin).
    pub fn plate_rect(&self) -> (f64, f64, f64, f64) {
        let (a, b, c, d) = self.pattern_rect();
        let m = self.margin;
        (a - m, b - m, c + m, d + m)
    }

    /// The square (column, row) holding board point (x, y), if inside the pattern.
    pub fn square_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (x0, y0, x1, y1) = self.pattern_rect();
        if x < x0 || y < y0 || x >= x1 || y >= y1 {
            return None;
        }
        Some((
            ((x - x0) / self.square) as usize,
            ((y - y0) / self.square) as usize,
        ))
    }

    /// True when square (column, row) is a hole (the top-left square is steel).
    pub fn is_hole(&self, column: usize, row: usize) -> bool {
        (column + row) % 2 == 1
    }
}

/// An analytic primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// The inside of an axis-aligned box (the room): floor, ceiling and walls.
    Room {
        /// Lower corner.
        min: Point3<f64>,
        /// Upper corner.
        max: Point3<f64>,
    },
    /// An oriented box, `half` extents in its local frame.
    Cuboid {
        /// Pose of the box centre.
        world_from_local: Isometry3<f64>,
        /// Half extents along the local axes.
        half: Vector3<f64>,
    },
    /// A sphere.
    Sphere {
        /// Centre.
        center: Point3<f64>,
        /// Radius.
        radius: f64,
    },
    /// A capsule: the points within `radius` of the local segment (0,0,0)–(0,0,length).
    Capsule {
        /// Pose of the segment's start; the segment runs along local +z.
        world_from_local: Isometry3<f64>,
        /// Segment length.
        length: f64,
        /// Radius.
        radius: f64,
    },
    /// An ellipsoid with semi-axes `radii` along its local axes.
    Ellipsoid {
        /// Pose of the centre.
        world_from_local: Isometry3<f64>,
        /// Semi-axes.
        radii: Vector3<f64>,
    },
    /// The hollow chessboard's plate (zero thickness; the holes let rays through).
    Board {
        /// Pose of the board frame.
        world_from_board: Isometry3<f64>,
        /// Geometry.
        board: BoardSpec,
    },
}

/// What an object is, for masks and ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectClass {
    /// Room and furniture.
    Static,
    /// A body part of person `id` (1-based).
    Person {
        /// Person number, 1-based.
        id: u8,
    },
    /// The calibration board's plate.
    Board,
}

/// Surface appearance in every modality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Visible albedo.
    pub texture: Texture,
    /// Mean surface temperature, °C.
    pub temperature: f64,
    /// Amplitude of smooth spatial temperature variation, °C.
    pub temp_variation: f64,
    /// Near-infrared reflectance relative to visible luminance (Kinect IR image).
    pub ir_gain: f32,
}

impl Material {
    /// A material with the given texture at room temperature.
    pub fn new(texture: Texture, temperature: f64) -> Material {
        Material {
            texture,
            temperature,
            temp_variation: 0.4,
            ir_gain: 1.0,
        }
    }
}

/// One object of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Object {
    /// Geometry.
    pub shape: Shape,
    /// Appearance.
    pub material: Material,
    /// What it is.
    pub class: ObjectClass,
}

/// A directional light; Lambertian shading without shadows, so colour is view-independent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit direction towards the light, world frame.
    pub direction: Vector3<f64>,
    /// Intensity added to the ambient term on a surface facing the light.
    pub power: f64,
}

/// Objects and lights.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// The objects; indices are object ids in renders.
    pub objects: Vec<Object>,
    /// Lamps.
    pub lights: Vec<Light>,
    /// Ambient light level.
    pub ambient: f64,
    /// Materials of the room's floor and ceiling (the walls use the room object's material);
    /// `None`: the room's material everywhere.
    pub room_faces: Option<[Material; 2]>,
    /// Bounding spheres of the objects (centre, radius²), `None` for the room.
    bounds: Vec<Option<(Point3<f64>, f64)>>,
}

/// The terms of every object's ray tests that depend only on the ray origin
/// ([`Scene::ray_origin`]).
#[derive(Debug, Clone)]
pub struct RayOrigin {
    o: Point3<f64>,
    objects: Vec<OriginObject>,
}

#[derive(Debug, Clone, Copy)]
struct OriginObject {
    terms: OriginTerms,
    /// Bounding sphere: centre minus origin, its squared norm, radius², and a radius a little
    /// above the true one.
    bound: Option<(Vector3<f64>, f64, f64, f64)>,
}

/// What [`Scene::surface_cached`] remembers between calls: the texture cells and noise
/// lattice square last used, and the last face's reseeded texture seed.
#[derive(Debug, Clone, Default)]
pub struct SurfaceCache {
    texture: TexCache,
    noise: NoiseCache,
    reseeded: Option<((u64, u8), u64)>,
}

/// The appearance of a surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Shaded colour, 0..1.
    pub colour: [f32; 3],
    /// Albedo luminance (for the IR image).
    pub albedo_luma: f32,
    /// Texture patch id.
    pub patch: u32,
    /// Temperature, °C.
    pub temperature: f64,
}

impl Shape {
    /// A sphere bounding the shape (centre, radius); `None` for the room (unbounded from inside).
    pub fn bounds(&self) -> Option<(Point3<f64>, f64)> {
        match *self {
            Shape::Room { .. } => None,
            Shape::Cuboid {
                world_from_local,
                half,
            } => Some((
                Point3::from(world_from_local.translation.vector),
                half.norm() * 1.0001,
            )),
            Shape::Sphere { center, radius } => Some((center, radius * 1.0001)),
            Shape::Capsule {
                world_from_local,
                length,
                radius,
            } => Some((
                world_from_local * Point3::new(0.0, 0.0, 0.5 * length),
                (0.5 * length + radius) * 1.0001,
            )),
            Shape::Ellipsoid {
                world_from_local,
                radii,
            } => Some((
                Point3::from(world_from_local.translation.vector),
                radii.max() * 1.0001,
            )),
            Shape::Board {
                world_from_board,
                board,
            } => {
                let (a, b, c, d) = board.plate_rect();
                let centre = Point3::new(0.5 * (a + c), 0.5 * (b + d), 0.5 * board.paper_gap);
                let r = (0.5 * (c - a)).hypot(0.5 * (d - b)) + board.paper_gap;
                Some((world_from_board * centre, r * 1.0001))
            }
        }
    }

    /// The corners of a box holding the shape, world frame; `None` for the room.
    pub fn hull_corners(&self) -> Option<[Point3<f64>; 8]> {
        let (pose, lo, hi) = match *self {
            Shape::Room { .. } => return None,
            Shape::Cuboid {
                world_from_local,
                half,
            } => (world_from_local, -half, half),
            Shape::Sphere { center, radius } => {
                let r = Vector3::repeat(radius);
                (Isometry3::translation(center.x, center.y, center.z), -r, r)
            }
            Shape::Capsule {
                world_from_local,
                length,
                radius,
            } => (
                world_from_local,
                Vector3::repeat(-radius),
                Vector3::new(radius, radius, length + radius),
            ),
            Shape::Ellipsoid {
                world_from_local,
                radii,
            } => (world_from_local, -radii, radii),
            Shape::Board {
                world_from_board,
                board,
            } => {
                let (a, b, c, d) = board.plate_rect();
                (
                    world_from_board,
                    Vector3::new(a, b, -board.paper_gap),
                    Vector3::new(c, d, board.paper_gap),
                )
            }
        };
        Some(std::array::from_fn(|k| {
            let pick = |bit: usize, axis: usize| if k & bit == 0 { lo[axis] } else { hi[axis] };
            pose * Point3::new(pick(1, 0), pick(2, 1), pick(4, 2))
        }))
    }

    /// Nearest intersection with `t` in (T_MIN, t_max).
    #[inline]
    pub fn intersect(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> Option<Hit> {
        self.intersect_from(&self.origin_terms(o), o, d, t_max)
    }

    /// The terms of [`Shape::intersect`] that depend on the ray origin `o` only.
    fn origin_terms(&self, o: &Point3<f64>) -> OriginTerms {
        match self {
            Shape::Room { min, max } => OriginTerms::Room {
                to_min: [min[0] - o[0], min[1] - o[1], min[2] - o[2]],
                to_max: [max[0] - o[0], max[1] - o[1], max[2] - o[2]],
            },
            Shape::Cuboid {
                world_from_local,
                half,
            } => {
                let lo = world_from_local.inverse_transform_point(o);
                OriginTerms::Cuboid {
                    lo,
                    to_faces: [0, 1, 2].map(|i| (-half[i] - lo[i], half[i] - lo[i])),
                }
            }
            Shape::Board {
                world_from_board, ..
            } => OriginTerms::Local {
                lo: world_from_board.inverse_transform_point(o),
            },
            Shape::Sphere { center, radius } => {
                let oc = o - center;
                OriginTerms::Sphere {
                    c: oc.norm_squared() - radius * radius,
                    oc,
                }
            }
            Shape::Capsule {
                world_from_local,
                length,
                radius,
            } => {
                let lo = world_from_local.inverse_transform_point(o);
                let o = lo.coords;
                let r = *radius;
                let cap = |cz: f64| {
                    let oc = Vector3::new(o.x, o.y, o.z - cz);
                    (oc, oc.norm_squared() - r * r)
                };
                OriginTerms::Capsule {
                    lo,
                    c: o.x * o.x + o.y * o.y - r * r,
                    caps: [cap(0.0), cap(*length)],
                }
            }
            Shape::Ellipsoid {
                world_from_local,
                radii,
            } => {
                let lo = world_from_local.inverse_transform_point(o).coords;
                let so = lo.component_div(radii);
                OriginTerms::Ellipsoid {
                    c: so.norm_squared() - 1.0 * 1.0,
                    so,
                }
            }
        }
    }

    /// [`Shape::intersect`] with the origin's terms computed beforehand (`terms` must be
    /// `self.origin_terms(o)`).
    #[inline]
    fn intersect_from(
        &self,
        terms: &OriginTerms,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        t_max: f64,
    ) -> Option<Hit> {
        match (self, terms) {
            (Shape::Room { .. }, OriginTerms::Room { to_min, to_max }) => {
                room_hit(to_min, to_max, o, d, t_max)
            }
            (
                Shape::Cuboid {
                    world_from_local,
                    half,
                },
                OriginTerms::Cuboid { lo, to_faces },
            ) => {
                let ld = world_from_local.inverse_transform_vector(d);
                let (t, axis, sign) = slab(lo, to_faces, &ld, half, t_max)?;
                let p = lo + ld * t;
                let mut n = Vector3::zeros();
                n[axis] = sign;
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                Some(Hit {
                    t,
                    normal: world_from_local.transform_vector(&n),
                    u: p[a] + half[a],
                    v: p[b] + half[b],
                    face: (2 * axis + usize::from(sign > 0.0)) as u8,
                })
            }
            (Shape::Sphere { center, radius }, OriginTerms::Sphere { oc, c }) => {
                let t = sphere_t_c(oc, *c, d)?;
                if t >= t_max {
                    return None;
                }
                let p = o + d * t - center;
                let n = p / *radius;
                Some(Hit {
                    t,
                    normal: n,
                    u: p.y.atan2(p.x) * radius,
                    v: p.z,
                    face: 0,
                })
            }
            (
                Shape::Capsule {
                    world_from_local,
                    length,
                    radius,
                },
                OriginTerms::Capsule { lo, c, caps },
            ) => {
                let ld = world_from_local.inverse_transform_vector(d);
                let (t, n) = capsule_hit(&lo.coords, *c, caps, &ld, *length, *radius)?;
                if t >= t_max {
                    return None;
                }
                let p = lo + ld * t;
                Some(Hit {
                    t,
                    normal: world_from_local.transform_vector(&n),
                    u: p.y.atan2(p.x) * radius,
                    v: p.z,
                    face: 0,
                })
            }
            (
                Shape::Ellipsoid {
                    world_from_local,
                    radii,
                },
                OriginTerms::Ellipsoid { so, c },
            ) => {
                let ld = world_from_local.inverse_transform_vector(d);
                let sd = ld.component_div(radii);
                let t = sphere_t_c(so, *c, &sd)?;
                if t >= t_max {
                    return None;
                }
                let q = so + sd * t;
                let n_local = q.component_div(radii).normalize();
                Some(Hit {
                    t,
                    normal: world_from_local.transform_vector(&n_local),
                    u: q.y.atan2(q.x) * 0.5 * (radii.x + radii.y),
                    v: q.z * radii.z,
                    face: 0,
                })
            }
            (
                Shape::Board {
                    world_from_board,
                    board,
                },
                OriginTerms::Local { lo },
            ) => {
                let ld = world_from_board.inverse_transform_vector(d);
                if ld.z.abs() < 1e-15 {
                    return None;
                }
                let t = -lo.z / ld.z;
                if t <= T_MIN || t >= t_max {
                    return None;
                }
                let p = lo + ld * t;
                let (a, b, c, e) = board.plate_rect();
                if p.x < a || p.y < b || p.x >= c || p.y >= e {
                    return None;
                }
                if let Some((i, j)) = board.square_at(p.x, p.y) {
                    if board.is_hole(i, j) {
                        return None;
                    }
                }
                let n = Vector3::new(0.0, 0.0, -ld.z.signum());
                Some(Hit {
                    t,
                    normal: world_from_board.transform_vector(&n),
                    u: p.x,
                    v: p.y,
                    face: 0,
                })
            }
            _ => unreachable!("origin terms of another shape"),
        }
    }
}

/// What [`Shape::intersect`] computes from the ray origin alone; camera rays share their origin,
/// so this is computed once per object and camera pose instead of once per ray.
#[derive(Debug, Clone, Copy)]
enum OriginTerms {
    /// Room: the corners relative to the origin.
    Room { to_min: [f64; 3], to_max: [f64; 3] },
    /// Cuboid: the origin in the local frame, and per axis the lower and upper faces'
    /// coordinates relative to it.
    Cuboid {
        lo: Point3<f64>,
        to_faces: [(f64, f64); 3],
    },
    /// Board: the origin in the board frame.
    Local { lo: Point3<f64> },
    /// Sphere: origin minus centre and the constant term of the quadratic.
    Sphere { oc: Vector3<f64>, c: f64 },
    /// Capsule: the local origin, the cylinder's constant term, and per end cap the origin
    /// relative to the cap's centre and the cap's constant term.
    Capsule {
        lo: Point3<f64>,
        c: f64,
        caps: [(Vector3<f64>, f64); 2],
    },
    /// Ellipsoid: the local origin scaled to the unit sphere and its constant term.
    Ellipsoid { so: Vector3<f64>, c: f64 },
}

#[inline]
fn room_hit(
    to_min: &[f64; 3],
    to_max: &[f64; 3],
    o: &Point3<f64>,
    d: &Vector3<f64>,
    t_max: f64,
) -> Option<Hit> {
    let mut best = f64::INFINITY;
    let mut axis = 0;
    for i in 0..3 {
        let t = if d[i] > 0.0 {
            to_max[i] / d[i]
        } else if d[i] < 0.0 {
            to_min[i] / d[i]
        } else {
            continue;
        };
        if t < best {
            best = t;
            axis = i;
        }
    }
    if !(best > T_MIN && best < t_max) {
        return None;
    }
    let p = o + d * best;
    let positive = d[axis] > 0.0;
    let mut n = Vector3::zeros();
    n[axis] = if positive { -1.0 } else { 1.0 };
    // Floor/ceiling use (x, y); walls use the horizontal coordinate along them and z.
    let (u, v) = match axis {
        0 => (p.y, p.z),
        1 => (p.x, p.z),
        _ => (p.x, p.y),
    };
    Some(Hit {
        t: best,
        normal: n,
        u,
        v,
        face: (2 * axis + usize::from(positive)) as u8,
    })
}

/// Entering hit of a ray with an axis-aligned box centred at the origin: (t, axis, sign of the
/// outward normal). `None` when missed or when the origin is inside. `to_faces`: per axis
/// `(-half - o, half - o)`.
#[inline]
fn slab(
    o: &Point3<f64>,
    to_faces: &[(f64, f64); 3],
    d: &Vector3<f64>,
    half: &Vector3<f64>,
    t_max: f64,
) -> Option<(f64, usize, f64)> {
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut axis = 0;
    let mut sign = 1.0;
    for i in 0..3 {
        if d[i].abs() < 1e-300 {
            if o[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[i];
        let t1 = to_faces[i].0 * inv;
        let t2 = to_faces[i].1 * inv;
        let (ta, tb, s) = if t1 < t2 {
            (t1, t2, -1.0)
        } else {
            (t2, t1, 1.0)
        };
        if ta > t_near {
            t_near = ta;
            axis = i;
            sign = s;
        }
        t_far = t_far.min(tb);
        if t_near > t_far || t_near >= t_max {
            return None;
        }
    }
    (t_near > T_MIN && t_near <= t_far).then_some((t_near, axis, sign))
}

/// Near root of |o + t d| = r (origin outside the sphere), if in front; `c` is the constant
/// term `|o|² - r²`.
#[inline]
fn sphere_t_c(o: &Vector3<f64>, c: f64, d: &Vector3<f64>) -> Option<f64> {
    if c <= 0.0 {
        return None;
    }
    let a = d.norm_squared();
    let b = o.dot(d);
    let disc = b * b - a * c;
    if disc < 0.0 || b >= 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > T_MIN).then_some(t)
}

/// Capsule along local z from 0 to `len`: (t, local normal). `c`: the cylinder's constant
/// term `o.x² + o.y² - r²`; `caps`: per end (z = 0, z = len) the origin relative to the cap's
/// centre and the cap sphere's constant term.
#[inline]
fn capsule_hit(
    o: &Vector3<f64>,
    c: f64,
    caps: &[(Vector3<f64>, f64); 2],
    d: &Vector3<f64>,
    len: f64,
    r: f64,
) -> Option<(f64, Vector3<f64>)> {
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-300 {
        let b = o.x * d.x + o.y * d.y;
        let disc = b * b - a * c;
        if disc >= 0.0 && c > 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let z = o.z + t * d.z;
            if t > T_MIN && (0.0..=len).contains(&z) {
                let p = o + d * t;
                best = Some((t, Vector3::new(p.x, p.y, 0.0) / r));
            }
        }
    }
    for (&(oc, c), below) in caps.iter().zip([true, false]) {
        if let Some(t) = sphere_t_c(&oc, c, d) {
            let z = o.z + t * d.z;
            let cap_side = if below { z <= 0.0 } else { z >= len };
            if cap_side && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, (oc + d * t) / r));
            }
        }
    }
    best
}

impl Scene {
    /// A scene of objects and lights.
    pub fn new(objects: Vec<Object>, lights: Vec<Light>, ambient: f64) -> Scene {
        let bounds = objects
            .iter()
            .map(|o| o.shape.bounds().map(|(c, r)| (c, r * r)))
            .collect();
        Scene {
            objects,
            lights,
            ambient,
            room_faces: None,
            bounds,
        }
    }

    /// Add an object.
    pub fn push(&mut self, object: Object) {
        self.bounds
            .push(object.shape.bounds().map(|(c, r)| (c, r * r)));
        self.objects.push(object);
    }

    /// Nearest hit among `candidates` (object indices) with `t < t_max`: (object, hit).
    #[inline]
    pub fn trace(
        &self,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        candidates: &[u32],
        t_max: f64,
    ) -> Option<(u32, Hit)> {
        self.trace_hinted(o, d, candidates, t_max, None)
    }

    /// [`Scene::trace`], testing object `hint` first (e.g. what the neighbouring pixel saw): a
    /// close first hit lets the bounding-sphere test skip most other candidates. The result is
    /// the same as without the hint.
    #[inline]
    pub fn trace_hinted(
        &self,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        candidates: &[u32],
        t_max: f64,
        hint: Option<u32>,
    ) -> Option<(u32, Hit)> {
        self.trace_from(&self.ray_origin(o), d, candidates, t_max, hint)
    }

    /// The origin-dependent terms of every object's tests, for many rays from `o`.
    pub fn ray_origin(&self, o: &Point3<f64>) -> RayOrigin {
        let objects = self
            .objects
            .iter()
            .zip(&self.bounds)
            .map(|(object, bound)| OriginObject {
                terms: object.shape.origin_terms(o),
                bound: bound.map(|(c, r2)| {
                    let oc = c - o;
                    (oc, oc.norm_squared(), r2, r2.sqrt() * (1.0 + 1e-9))
                }),
            })
            .collect();
        RayOrigin { o: *o, objects }
    }

    /// [`Scene::trace_hinted`] for a ray from the origin of `origin` (made by
    /// [`Scene::ray_origin`] of this scene).
    #[inline]
    pub fn trace_from(
        &self,
        origin: &RayOrigin,
        d: &Vector3<f64>,
        candidates: &[u32],
        t_max: f64,
        hint: Option<u32>,
    ) -> Option<(u32, Hit)> {
        let o = &origin.o;
        let mut best: Option<(u32, Hit)> = None;
        let mut limit = t_max;
        if let Some(i) = hint.filter(|i| (*i as usize) < self.objects.len()) {
            let terms = &origin.objects[i as usize].terms;
            if let Some(h) = self.objects[i as usize]
                .shape
                .intersect_from(terms, o, d, limit)
            {
                limit = h.t;
                best = Some((i, h));
            }
        }
        let inv_dd = 1.0 / d.norm_squared();
        let inv_len = inv_dd.sqrt();
        for &i in candidates {
            if Some(i) == hint {
                continue;
            }
            let prepared = &origin.objects[i as usize];
            // Cheap rejection by the bounding sphere: the ray misses it, or it lies entirely
            // beyond the best hit so far.
            if let Some((oc, oc2, r2, r_hi)) = &prepared.bound {
                let along = oc.dot(d);
                let miss2 = oc2 - along * along * inv_dd;
                if miss2 > *r2 {
                    continue;
                }
                // Entry parameter of the sphere, lower bound of any hit inside it.
                if oc2 > r2 && along > 0.0 {
                    // The entry parameter is at most along / |d|² (also after rounding), so
                    // when that is below the limit the square root cannot reject the object.
                    let t_centre = along * inv_dd;
                    if t_centre >= limit {
                        // A lower bound of the entry parameter: the centre's parameter less
                        // radius / |d|. With a margin far above the rounding of either
                        // computation, clearing the limit means the exact value clears it too.
                        let r_step = r_hi * inv_len;
                        if miss2 >= 0.0 && t_centre - r_step - 1e-9 * (t_centre + r_step) >= limit {
                            continue;
                        }
                        let t_enter = (along - ((r2 - miss2) / inv_dd).sqrt()) * inv_dd;
                        if t_enter >= limit {
                            continue;
                        }
                    }
                } else if oc2 > r2 {
                    // Sphere behind the origin.
                    continue;
                }
            }
            if let Some(h) =
                self.objects[i as usize]
                    .shape
                    .intersect_from(&prepared.terms, o, d, limit)
            {
                limit = h.t;
                best = Some((i, h));
            }
        }
        best
    }

    /// Nearest hit among all objects (slow path for arbitrary rays).
    pub fn trace_all(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> Option<(u32, Hit)> {
        let all: Vec<u32> = (0..self.objects.len() as u32).collect();
        self.trace(o, d, &all, t_max)
    }

    /// Appearance of object `id` at `hit` of a ray along `d`.
    #[inline]
    pub fn surface(&self, id: u32, hit: &Hit, d: &Vector3<f64>, what: Channels) -> SurfaceSample {
        self.surface_cached(id, hit, d, what, &mut SurfaceCache::default())
    }

    /// [`Scene::surface`] through `cache` (for neighbouring pixels, which mostly see the same
    /// texture cells).
    #[inline]
    pub fn surface_cached(
        &self,
        id: u32,
        hit: &Hit,
        d: &Vector3<f64>,
        what: Channels,
        cache: &mut SurfaceCache,
    ) -> SurfaceSample {
        let object = &self.objects[id as usize];
        let m = match (&object.shape, &self.room_faces, hit.face) {
            (Shape::Room { .. }, Some(faces), 4) => &faces[0],
            (Shape::Room { .. }, Some(faces), 5) => &faces[1],
            _ => &object.material,
        };
        let visible = what.colour || what.ir;
        let tex = if !visible {
            crate::texture::TexSample {
                rgb: [0.0; 3],
                patch: 0,
            }
        } else if hit.face == 0 {
            m.texture.eval_cached(hit.u, hit.v, &mut cache.texture)
        } else {
            let key = (m.texture.seed, hit.face);
            let seed = match cache.reseeded {
                Some((k, seed)) if k == key => seed,
                _ => {
                    let seed = m.texture.reseeded(hit.face as u64).seed;
                    cache.reseeded = Some((key, seed));
                    seed
                }
            };
            Texture { seed, ..m.texture }.eval_cached(hit.u, hit.v, &mut cache.texture)
        };
        let mut n = hit.normal;
        if n.dot(d) > 0.0 {
            n = -n;
        }
        let mut light = self.ambient;
        for l in self.lights.iter().filter(|_| what.colour) {
            let cos = n.dot(&l.direction);
            if cos > 0.0 {
                light += l.power * cos;
            }
        }
        let light = light as f32;
        let colour = [
            (tex.rgb[0] * light).min(1.0),
            (tex.rgb[1] * light).min(1.0),
            (tex.rgb[2] * light).min(1.0),
        ];
        let albedo_luma = 0.3 * tex.rgb[0] + 0.59 * tex.rgb[1] + 0.11 * tex.rgb[2];
        let temperature = if !what.thermal {
            0.0
        } else if m.temp_variation > 0.0 {
            let seed = m.texture.seed ^ 0x7E4D ^ hit.face as u64;
            m.temperature
                + m.temp_variation * value_noise_cached(seed, hit.u, hit.v, 0.35, &mut cache.noise)
        } else {
            m.temperature
        };
        SurfaceSample {
            colour,
            albedo_luma,
            patch: tex.patch,
            temperature,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn pose(t: [f64; 3], axis_angle: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
        )
    }

    /// Check a hit against the implicit surface distance, by ray marching numerically.
    fn check_on_surface(
        shape: &Shape,
        o: Point3<f64>,
        d: Vector3<f64>,
        sdf: impl Fn(Point3<f64>) -> f64,
    ) {
        let h = shape.intersect(&o, &d, 1e9).unwrap();
        let p = o + d * h.t;
        assert!(sdf(p).abs() < 1e-9, "{shape:?}: sdf {}", sdf(p));
        // Nothing hit before: march coarse steps and check the sdf stays positive.
        for k in 1..200 {
            let q = o + d * (h.t * k as f64 / 200.0 * 0.999);
            assert!(sdf(q) > -1e-12);
        }
        assert!(h.normal.dot(&d) < 0.0);
        assert!((h.normal.norm() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn primitives_hit_their_surfaces() {
        let o = Point3::new(0.1, -0.05, -3.0);
        let cap_pose = pose([0.05, 0.0, 0.0], [1.2, 0.3, 0.1]);
        let cap = Shape::Capsule {
            world_from_local: cap_pose,
            length: 0.4,
            radius: 0.1,
        };
        let ell_pose = pose([0.0, 0.05, 0.1], [0.2, -0.5, 0.7]);
        let radii = Vector3::new(0.3, 0.15, 0.2);
        let ell = Shape::Ellipsoid {
            world_from_local: ell_pose,
            radii,
        };
        let box_pose = pose([0.0, 0.0, 0.2], [0.3, 0.2, -0.4]);
        let half = Vector3::new(0.3, 0.2, 0.1);
        let cuboid = Shape::Cuboid {
            world_from_local: box_pose,
            half,
        };
        for k in 0..50 {
            let d = Vector3::new(
                0.04 * ((k % 7) as f64 - 3.0),
                0.03 * ((k % 5) as f64 - 2.0),
                1.0,
            );
            if cap.intersect(&o, &d, 1e9).is_some() {
                check_on_surface(&cap, o, d, |p| {
                    let l = cap_pose.inverse_transform_point(&p);
                    let z = l.z.clamp(0.0, 0.4);
                    (l.coords - Vector3::new(0.0, 0.0, z)).norm() - 0.1
                });
            }
            if ell.intersect(&o, &d, 1e9).is_some() {
                check_on_surface(&ell, o, d, |p| {
                    // Not a true distance, but zero exactly on the surface and positive outside.
                    let l = ell_pose.inverse_transform_point(&p).coords;
                    l.component_div(&radii).norm() - 1.0
                });
            }
            if cuboid.intersect(&o, &d, 1e9).is_some() {
                check_on_surface(&cuboid, o, d, |p| {
                    let l = box_pose.inverse_transform_point(&p).coords;
                    let q = l.abs() - half;
                    q.map(|v| v.max(0.0)).norm() + q.max().min(0.0)
                });
            }
        }
        // The central ray hits all three.
        let d = Vector3::new(0.0, 0.0, 1.0);
        assert!(cap.intersect(&o, &d, 1e9).is_some());
        assert!(ell.intersect(&o, &d, 1e9).is_some());
        assert!(cuboid.intersect(&o, &d, 1e9).is_some());
    }

    #[test]
    fn room_is_hit_from_inside_with_wall_coordinates() {
        let room = Shape::Room {
            min: Point3::new(0.0, 0.0, 0.0),
            max: Point3::new(8.0, 6.0, 3.0),
        };
        let o = Point3::new(4.0, 1.0, 1.5);
        let h = room
            .intersect(&o, &Vector3::new(0.0, 2.0, 0.0), 1e9)
            .unwrap();
        assert!((h.t - 2.5).abs() < 1e-12);
        assert_eq!((h.u, h.v), (4.0, 1.5));
        assert_eq!(h.normal, Vector3::new(0.0, -1.0, 0.0));
        let floor = room
            .intersect(&o, &Vector3::new(0.0, 1.0, -1.0), 1e9)
            .unwrap();
        assert!((floor.t - 1.5).abs() < 1e-12);
    }

    #[test]
    fn board_has_holes_where_the_pattern_says() {
        let spec = BoardSpec::default();
        let board = Shape::Board {
            world_from_board: Isometry3::translation(0.0, 0.0, 1.0),
            board: spec,
        };
        let s = spec.square;
        let o = Point3::origin();
        // Centre of square (0,0) (steel) and (1,0) (hole).
        let steel = Vector3::new(-0.5 * s, -0.5 * s, 1.0);
        let hole = Vector3::new(0.5 * s, -0.5 * s, 1.0);
        assert!(board.intersect(&o, &steel, 1e9).is_some());
        assert!(board.intersect(&o, &hole, 1e9).is_none());
        assert_eq!(spec.corner_points().len(), 18);
        assert_eq!(spec.inner_corners(), (6, 3));
    }
}

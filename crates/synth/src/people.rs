//! People: articulated bodies that walk, stand or sit.
//!
//! A body is eleven primitives in a person frame (x forward, y left, z up, origin on the floor
//! between the feet): head and torso ellipsoids, a neck, upper and lower arms, thighs and shins
//! as capsules. Limbs hang from their joints and swing about the lateral axis; while walking the
//! hips swing ±23° with the gait phase (two steps per 1.3 m), knees flex during the swing, arms
//! swing against the legs and the pelvis bobs. Standing people sway and gesture, sitting people sit
//! on a chair with thighs level and gesture with their forearms. Clothing is textured (so an
//! unmasked tracker does latch onto people) and the textures live in each part's own frame, so
//! they move rigidly with the limb. Temperatures: skin 33.5–34.1 °C, shirts 31–32 °C, trousers
//! 30.8–31.5 °C, each with ±0.25 °C smooth variation.
//!
//! The geometry of every part is exported per frame ([`PersonGeometry`]) in world coordinates,
//! with a distance function, so later stages can count map points near people.

use crate::rng::Rng;
use crate::scene::{Material, Object, ObjectClass, Shape};
use crate::texture::{palettes, Texture};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A closed walking path: a stadium (two straight lanes joined by half circles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stadium {
    /// Centre on the floor (x, y), metres.
    pub center: [f64; 2],
    /// Direction of the straight lanes (radians from the world x axis).
    pub direction: f64,
    /// Half length of the straight lanes.
    pub half_length: f64,
    /// Radius of the turns (half the distance between the lanes).
    pub radius: f64,
}

impl Stadium {
    /// Perimeter, metres.
    pub fn perimeter(&self) -> f64 {
        4.0 * self.half_length + TAU * self.radius
    }

    /// Position (x, y) and heading at arc length `s` (wraps around).
    pub fn at(&self, s: f64) -> ([f64; 2], f64) {
        let (l, r) = (self.half_length, self.radius);
        let s = s.rem_euclid(self.perimeter());
        let (a, n) = (
            [self.direction.cos(), self.direction.sin()],
            [-self.direction.sin(), self.direction.cos()],
        );
        // Local coordinates: along a (x) and n (y).
        let (lx, ly, heading) = if s < 2.0 * l {
            (-l + s, -r, 0.0)
        } else if s < 2.0 * l + PI * r {
            let phi = (s - 2.0 * l) / r;
            (l + r * phi.sin(), -r * phi.cos(), phi)
        } else if s < 4.0 * l + PI * r {
            (l - (s - 2.0 * l - PI * r), r, PI)
        } else {
            let phi = (s - 4.0 * l - PI * r) / r;
            (-l - r * phi.sin(), r * phi.cos(), PI + phi)
        };
        (
            [
                self.center[0] + lx * a[0] + ly * n[0],
                self.center[1] + lx * a[1] + ly * n[1],
            ],
            self.direction + heading,
        )
    }
}

/// What a person does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behaviour {
    /// Walk around a stadium path at `speed` m/s, starting at arc length `start`.
    Walk {
        /// The path.
        path: Stadium,
        /// Walking speed, m/s.
        speed: f64,
        /// Arc length at t = 0.
        start: f64,
    },
    /// Stand at a place, facing `heading`, swaying and gesturing.
    Stand {
        /// Floor position.
        position: [f64; 2],
        /// Facing direction, radians.
        heading: f64,
    },
    /// Sit on a seat of height `seat` at a place, facing `heading`, gesturing.
    Sit {
        /// Floor position below the hips.
        position: [f64; 2],
        /// Facing direction, radians.
        heading: f64,
        /// Seat height, metres.
        seat: f64,
    },
}

impl Behaviour {
    /// Short name for the geometry file.
    pub fn name(&self) -> &'static str {
        match self {
            Behaviour::Walk { .. } => "walking",
            Behaviour::Stand { .. } => "standing",
            Behaviour::Sit { .. } => "sitting",
        }
    }
}

/// One person: body size, clothing, temperatures, behaviour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonSpec {
    /// 1-based id (used in renders and geometry files).
    pub id: u8,
    /// Height, metres.
    pub height: f64,
    /// Girth factor (1 = average).
    pub girth: f64,
    /// Shirt material.
    pub shirt: Material,
    /// Trousers material.
    pub trousers: Material,
    /// Skin material.
    pub skin: Material,
    /// Short sleeves (forearms are skin).
    pub short_sleeves: bool,
    /// What the person does.
    pub behaviour: Behaviour,
    /// Phase offset of gestures and sway.
    pub phase: f64,
}

impl PersonSpec {
    /// A random person (size, clothes, temperatures) doing `behaviour`.
    pub fn random(id: u8, behaviour: Behaviour, rng: &mut Rng) -> PersonSpec {
        let cloth = |rng: &mut Rng, contrast: f32, temp: f64| {
            let mut palette = palettes::CLOTH;
            palette.rotate_left(rng.below(4));
            let base = palettes::BRIGHT[rng.below(4)];
            let base = [base[0] * 0.6, base[1] * 0.6, base[2] * 0.6];
            Material {
                texture: Texture {
                    seed: rng.next_u64(),
                    base,
                    palette,
                    contrast,
                    scales: [0.25, 0.09, 0.035],
                    density: 0.75,
                },
                temperature: temp,
                temp_variation: 0.25,
                ir_gain: 1.0,
            }
        };
        let shirt_temp = rng.range(31.0, 32.0);
        let shirt = cloth(rng, 0.85, shirt_temp);
        let trousers_temp = rng.range(30.8, 31.5);
        let trousers = cloth(rng, 0.6, trousers_temp);
        let tone = palettes::SKIN[rng.below(4)];
        let skin = Material {
            texture: Texture {
                seed: rng.next_u64(),
                base: tone,
                palette: [
                    [tone[0] * 0.8, tone[1] * 0.75, tone[2] * 0.7],
                    [0.15, 0.1, 0.08],
                    [tone[0] * 1.05, tone[1] * 0.9, tone[2] * 0.85],
                    [0.3, 0.2, 0.15],
                ],
                contrast: 0.35,
                scales: [0.12, 0.05, 0.02],
                density: 0.5,
            },
            temperature: rng.range(33.5, 34.1),
            temp_variation: 0.25,
            ir_gain: 1.0,
        };
        PersonSpec {
            id,
            height: rng.range(1.62, 1.88),
            girth: rng.range(0.9, 1.12),
            shirt,
            trousers,
            skin,
            short_sleeves: rng.uniform() < 0.5,
            behaviour,
            phase: rng.range(0.0, TAU),
        }
    }

    /// Floor position (x, y) and heading at time `t`.
    pub fn placement(&self, t: f64) -> ([f64; 2], f64) {
        match self.behaviour {
            Behaviour::Walk { path, speed, start } => path.at(start + speed * t),
            Behaviour::Stand { position, heading } => {
                (position, heading + 0.25 * (0.31 * t + self.phase).sin())
            }
            Behaviour::Sit {
                position, heading, ..
            } => (position, heading + 0.1 * (0.23 * t + self.phase).sin()),
        }
    }

    /// The body parts at time `t` (world frame), with their materials.
    pub fn parts(&self, t: f64) -> Vec<(BodyPart, Material)> {
        let s = self.height / 1.75;
        let g = self.girth;
        let (pos, heading) = self.placement(t);
        let ph = self.phase;
        // Joint angles (radians): swing positive = distal end forward.
        struct Pose_ {
            hip_z: f64,
            thigh: [f64; 2],
            knee: [f64; 2],
            arm: [f64; 2],
            elbow: [f64; 2],
            lean: f64,
            head_yaw: f64,
            head_pitch: f64,
        }
        let pose = match self.behaviour {
            Behaviour::Walk { speed, start, .. } => {
                let phi = TAU * (start + speed * t) / (1.3 * s) + ph;
                let (sp, cp) = (phi.sin(), phi.cos());
                let cq = (phi + PI).cos();
                Pose_ {
                    hip_z: 0.92 * s - 0.012 * (1.0 - (2.0 * phi).cos()),
                    thigh: [0.40 * sp, -0.40 * sp],
                    knee: [0.08 + 0.6 * cp.max(0.0), 0.08 + 0.6 * cq.max(0.0)],
                    arm: [-0.35 * sp, 0.35 * sp],
                    elbow: [0.25 + 0.2 * (-sp).max(0.0), 0.25 + 0.2 * sp.max(0.0)],
                    lean: 0.04,
                    head_yaw: 0.1 * (0.4 * t + ph).sin(),
                    head_pitch: 0.05,
                }
            }
            Behaviour::Stand { .. } => {
                let w = 0.5 * t + ph;
                Pose_ {
                    hip_z: 0.92 * s,
                    thigh: [0.02 * w.sin(), -0.02 * w.sin()],
                    knee: [0.03, 0.03],
                    arm: [0.1 + 0.05 * w.sin(), 0.35 + 0.25 * (0.9 * t + ph).sin()],
                    elbow: [0.2, 1.2 + 0.4 * (1.3 * t + 2.0 * ph).sin()],
                    lean: 0.02 * (0.7 * t).sin(),
                    head_yaw: 0.35 * (0.45 * t + ph).sin(),
                    head_pitch: 0.1 * (0.6 * t).sin(),
                }
            }
            Behaviour::Sit { seat, .. } => {
                let w = 0.8 * t + ph;
                Pose_ {
                    hip_z: seat + 0.075 * s * g,
                    thigh: [1.48, 1.45],
                    knee: [1.48 - 0.05, 1.45 - 0.12],
                    arm: [0.45 + 0.15 * w.sin(), 0.5 + 0.3 * (1.1 * t + ph).sin()],
                    elbow: [
                        1.0 + 0.2 * (0.7 * t).sin(),
                        1.1 + 0.35 * (1.5 * t + ph).sin(),
                    ],
                    lean: 0.08 + 0.05 * (0.3 * t + ph).sin(),
                    head_yaw: 0.4 * (0.35 * t + ph).sin(),
                    head_pitch: 0.12 * (0.5 * t + 1.0).sin(),
                }
            }
        };
        let world_from_person = Isometry3::from_parts(
            Translation3::new(pos[0], pos[1], 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading),
        );
        let torso_rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pose.lean);
        let hip = Point3::new(0.0, 0.0, pose.hip_z);
        // Points on the upper body rotate with the lean about the hip.
        let upper = |p: Vector3<f64>| hip + torso_rot * p;
        let limb = |start: Point3<f64>, swing: f64, abduct: f64| -> Isometry3<f64> {
            let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), abduct)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI - swing);
            world_from_person * Isometry3::from_parts(Translation3::from(start.coords), r)
        };
        let capsule = |pose: Isometry3<f64>, length: f64, radius: f64| Shape::Capsule {
            world_from_local: pose,
            length,
            radius,
        };
        let mut parts = Vec::with_capacity(10);
        let shirt = self.shirt;
        let trousers = self.trousers;
        let skin = self.skin;
        // Torso and neck.
        let torso_centre = upper(Vector3::new(0.0, 0.0, 0.27 * s));
        parts.push((
            BodyPart::new(
                "torso",
                Shape::Ellipsoid {
                    world_from_local: world_from_person
                        * Isometry3::from_parts(Translation3::from(torso_centre.coords), torso_rot),
                    radii: Vector3::new(0.12 * s * g, 0.19 * s * g, 0.29 * s),
                },
            ),
            shirt,
        ));
        let neck = upper(Vector3::new(0.0, 0.0, 0.50 * s));
        parts.push((
            BodyPart::new(
                "neck",
                capsule(
                    world_from_person
                        * Isometry3::from_parts(Translation3::from(neck.coords), torso_rot),
                    0.13 * s,
                    0.05 * s,
                ),
            ),
            skin,
        ));
        let head = upper(Vector3::new(0.0, 0.0, 0.72 * s));
        let head_rot = torso_rot
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pose.head_yaw)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pose.head_pitch);
        parts.push((
            BodyPart::new(
                "head",
                Shape::Ellipsoid {
                    world_from_local: world_from_person
                        * Isometry3::from_parts(Translation3::from(head.coords), head_rot),
                    radii: Vector3::new(0.10 * s, 0.085 * s, 0.115 * s),
                },
            ),
            skin,
        ));
        // Arms.
        let forearm = if self.short_sleeves { skin } else { shirt };
        for (k, side) in [(0usize, 1.0f64), (1, -1.0)] {
            let name = if k == 0 { "left" } else { "right" };
            let shoulder = upper(Vector3::new(0.0, side * 0.21 * s * g, 0.49 * s));
            let upper_len = 0.29 * s;
            let up = limb(shoulder, pose.arm[k] + pose.lean, side * 0.09);
            parts.push((
                BodyPart::new(
                    &format!("upper_arm_{name}"),
                    capsule(up, upper_len, 0.047 * s * g),
                ),
                shirt,
            ));
            let elbow_world = up * Point3::new(0.0, 0.0, upper_len);
            let elbow = world_from_person.inverse_transform_point(&elbow_world);
            let low = limb(elbow, pose.arm[k] + pose.lean + pose.elbow[k], side * 0.05);
            parts.push((
                BodyPart::new(
                    &format!("lower_arm_{name}"),
                    capsule(low, 0.33 * s, 0.038 * s),
                ),
                forearm,
            ));
        }
        // Legs.
        for (k, side) in [(0usize, 1.0f64), (1, -1.0)] {
            let name = if k == 0 { "left" } else { "right" };
            let hip_joint = Point3::new(0.0, side * 0.09 * s * g, pose.hip_z);
            let thigh_len = 0.43 * s;
            let th = limb(hip_joint, pose.thigh[k], side * 0.02);
            parts.push((
                BodyPart::new(
                    &format!("thigh_{name}"),
                    capsule(th, thigh_len, 0.075 * s * g),
                ),
                trousers,
            ));
            let knee_world = th * Point3::new(0.0, 0.0, thigh_len);
            let knee = world_from_person.inverse_transform_point(&knee_world);
            let sh = limb(knee, pose.thigh[k] - pose.knee[k], 0.0);
            parts.push((
                BodyPart::new(&format!("shin_{name}"), capsule(sh, 0.43 * s, 0.052 * s)),
                trousers,
            ));
        }
        parts
    }

    /// The scene objects of the body at time `t`.
    pub fn objects(&self, t: f64) -> Vec<Object> {
        self.parts(t)
            .into_iter()
            .map(|(part, material)| Object {
                shape: part.shape,
                material,
                class: ObjectClass::Person { id: self.id },
            })
            .collect()
    }

    /// The exported geometry at time `t`.
    pub fn geometry(&self, t: f64) -> PersonGeometry {
        PersonGeometry {
            id: self.id,
            behaviour: self.behaviour.name().to_string(),
            parts: self
                .parts(t)
                .into_iter()
                .map(|(p, _)| PartGeometry::of(&p))
                .collect(),
        }
    }
}

/// A named body part (internal form, a scene shape).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPart {
    /// Part name (`head`, `torso`, `upper_arm_left`, ...).
    pub name: String,
    /// Geometry.
    pub shape: Shape,
}

impl BodyPart {
    fn new(name: &str, shape: Shape) -> BodyPart {
        BodyPart {
            name: name.to_string(),
            shape,
        }
    }
}

/// The shape of one body part in world coordinates, as written to `people.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum PartShape {
    /// The points within `radius` of the segment a–b.
    Capsule {
        /// Segment start, metres.
        a: [f64; 3],
        /// Segment end.
        b: [f64; 3],
        /// Radius.
        radius: f64,
    },
    /// An ellipsoid: `center`, rotation `rotation_xyzw` (world_from_local quaternion, TUM order),
    /// semi-axes `radii` along the local axes.
    Ellipsoid {
        /// Centre.
        center: [f64; 3],
        /// world_from_local rotation as (qx, qy, qz, qw).
        rotation_xyzw: [f64; 4],
        /// Semi-axes.
        radii: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius.
        radius: f64,
    },
}

/// One named part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartGeometry {
    /// Part name.
    pub name: String,
    /// Shape and pose.
    #[serde(flatten)]
    pub shape: PartShape,
}

/// One person's body at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonGeometry {
    /// 1-based person id (the id in renders).
    pub id: u8,
    /// `walking`, `standing` or `sitting`.
    pub behaviour: String,
    /// Body parts.
    pub parts: Vec<PartGeometry>,
}

/// One line of `people.jsonl`: all people at one depth frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeopleFrame {
    /// Frame index.
    pub frame: usize,
    /// The depth image's timestamp, seconds.
    pub timestamp: f64,
    /// The people.
    pub people: Vec<PersonGeometry>,
}

fn arr(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

impl PartGeometry {
    fn of(part: &BodyPart) -> PartGeometry {
        let shape = match part.shape {
            Shape::Capsule {
                world_from_local,
                length,
                radius,
            } => PartShape::Capsule {
                a: arr(&(world_from_local * Point3::origin())),
                b: arr(&(world_from_local * Point3::new(0.0, 0.0, length))),
                radius,
            },
            Shape::Ellipsoid {
                world_from_local,
                radii,
            } => {
                let q = world_from_local.rotation.quaternion();
                PartShape::Ellipsoid {
                    center: arr(&Point3::from(world_from_local.translation.vector)),
                    rotation_xyzw: [q.i, q.j, q.k, q.w],
                    radii: [radii.x, radii.y, radii.z],
                }
            }
            Shape::Sphere { center, radius } => PartShape::Sphere {
                center: arr(&center),
                radius,
            },
            // Bodies are built from the three shapes above only.
            _ => PartShape::Sphere {
                center: [0.0; 3],
                radius: 0.0,
            },
        };
        PartGeometry {
            name: part.name.clone(),
            shape,
        }
    }

    /// Distance from `p` to the part's surface (0 inside). Exact for capsules and spheres; for
    /// ellipsoids the distance to the radial projection onto the surface (exact on the surface,
    /// an overestimate of at most a few millimetres within 5 cm of a body).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        match &self.shape {
            PartShape::Capsule { a, b, radius } => {
                let (a, b) = (Vector3::from(*a), Vector3::from(*b));
                let ab = b - a;
                let t = ((p.coords - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
                ((p.coords - (a + ab * t)).norm() - radius).max(0.0)
            }
            PartShape::Sphere { center, radius } => {
                ((p.coords - Vector3::from(*center)).norm() - radius).max(0.0)
            }
            PartShape::Ellipsoid {
                center,
                rotation_xyzw: q,
                radii,
            } => {
                let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    q[3], q[0], q[1], q[2],
                ));
                let local = rot.inverse() * (p.coords - Vector3::from(*center));
                let k = local.component_div(&Vector3::from(*radii)).norm();
                if k <= 1.0 {
                    0.0
                } else {
                    (local - local / k).norm()
                }
            }
        }
    }
}

impl PersonGeometry {
    /// Distance from `p` to the nearest body part (0 inside the body).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.parts
            .iter()
            .map(|part| part.distance(p))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Read `people.jsonl`: one [`PeopleFrame`] per line.
pub fn read_people_jsonl(path: &std::path::Path) -> crate::Result<Vec<PeopleFrame>> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::SynthError::io(path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| crate::SynthError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: e.to_string(),
            })
        })
        .collect()
}

/// Angle helper for layouts: a right angle.
pub const RIGHT_ANGLE: f64 = FRAC_PI_2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stadium_is_continuous_and_closed() {
        let s = Stadium {
            center: [4.0, 3.5],
            direction: 0.3,
            half_length: 1.5,
            radius: 0.5,
        };
        let n = 2000;
        let p = s.perimeter();
        let mut last = s.at(0.0);
        for i in 1..=n {
            let cur = s.at(p * i as f64 / n as f64);
            let step = (cur.0[0] - last.0[0]).hypot(cur.0[1] - last.0[1]);
            assert!((step - p / n as f64).abs() < 1e-3, "step {step}");
            last = cur;
        }
        assert!((last.0[0] - s.at(0.0).0[0]).abs() < 1e-9);
    }

    #[test]
    fn walking_body_is_plausible() {
        let mut rng = Rng::new(1, 2);
        let path = Stadium {
            center: [4.0, 3.5],
            direction: 0.0,
            half_length: 2.0,
            radius: 0.5,
        };
        let p = PersonSpec::random(
            1,
            Behaviour::Walk {
                path,
                speed: 1.2,
                start: 0.0,
            },
            &mut rng,
        );
        let mut min_z = f64::INFINITY;
        let mut max_z = f64::NEG_INFINITY;
        let mut swing = 0.0f64;
        for k in 0..60 {
            let t = k as f64 / 30.0;
            let g = p.geometry(t);
            assert_eq!(g.parts.len(), 11);
            for part in &g.parts {
                if let PartShape::Capsule { a, b, radius } = part.shape {
                    min_z = min_z.min(a[2].min(b[2]) - radius);
                    max_z = max_z.max(a[2].max(b[2]) + radius);
                    if part.name == "shin_left" {
                        swing = swing.max((b[0] - a[0]).abs());
                    }
                }
            }
            // The head is the highest part, at about the person's height.
            let head = g.parts.iter().find(|p| p.name == "head").unwrap();
            if let PartShape::Ellipsoid { center, radii, .. } = head.shape {
                assert!((center[2] + radii[2] - p.height).abs() < 0.08, "{center:?}");
            }
        }
        // Feet reach the floor, legs swing.
        assert!(min_z > -0.05 && min_z < 0.06, "lowest point {min_z}");
        assert!(swing > 0.15, "shin swing {swing}");
        assert!(max_z < p.height);
    }

    #[test]
    fn distance_is_zero_on_the_surface() {
        let mut rng = Rng::new(3, 2);
        let p = PersonSpec::random(
            2,
            Behaviour::Sit {
                position: [1.0, 1.0],
                heading: 0.5,
                seat: 0.46,
            },
            &mut rng,
        );
        let g = p.geometry(1.0);
        let objects = p.objects(1.0);
        for (o, part) in objects.iter().zip(&g.parts) {
            let (c, _) = o.shape.bounds().unwrap();
            // Cast from far away towards the part's centre: the hit lies on the body.
            let origin = Point3::new(c.x + 3.0, c.y - 2.0, c.z + 1.0);
            let d = c - origin;
            let h = o.shape.intersect(&origin, &d, 1e9).unwrap();
            let q = origin + d * h.t;
            assert!(g.distance(&q) < 1e-6, "{}", g.distance(&q));
            let out = q + h.normal * 0.05;
            assert!(part.distance(&out) > 0.03, "{}", part.distance(&out));
        }
    }
}

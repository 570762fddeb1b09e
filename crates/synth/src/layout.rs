//! Indoor rooms: walls, floor and ceiling with furniture along the walls.
//!
//! A room is an axis-aligned box (x east, y north, z up, floor at z = 0). Each wall is
//! furnished procedurally from the seed with shelves (with boxes and book rows), tables (with
//! boxes, a laptop or a monitor), cabinets, stacks of cardboard boxes and plants, at most 0.7 m
//! deep, leaving the middle of the room free for the camera and for people; posters hang above
//! low furniture, a door sits on the west wall and a radiator under the north wall's middle.
//! Every surface is textured at three octaves (see [`crate::texture`]), so there are no large
//! textureless areas. Temperatures: walls 22 °C, floor 21 °C, ceiling 23.5 °C, furniture
//! 21–23 °C; with warm distractors the radiator is at 48 °C, the monitor at 33 °C and a
//! lamp at 40 °C (otherwise all at room temperature).

use crate::rng::Rng;
use crate::scene::{Light, Material, Object, ObjectClass, Shape};
use crate::texture::{palettes, Texture};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// What to build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoomSpec {
    /// Size (x, y, z), metres.
    pub size: [f64; 3],
    /// Heat the radiator, the monitor and the lamp.
    pub warm_distractors: bool,
    /// A table with two chairs in front of the north wall, at this x (metres); for the sitting
    /// preset.
    pub meeting_table: Option<f64>,
}

/// A seat: where a sitting person's hips are (x, y), the facing direction and the seat height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seat {
    /// Floor position below the hips.
    pub position: [f64; 2],
    /// Facing direction, radians from +x.
    pub heading: f64,
    /// Seat height, metres.
    pub height: f64,
}

/// The built room.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Static objects (the room is object 0).
    pub objects: Vec<Object>,
    /// Lamps.
    pub lights: Vec<Light>,
    /// Ambient light.
    pub ambient: f64,
    /// Floor and ceiling materials (faces of the room object).
    pub room_faces: [Material; 2],
    /// Seats of the meeting table.
    pub seats: Vec<Seat>,
}

/// Furniture reaches at most this far from a wall.
pub const FURNITURE_DEPTH: f64 = 0.7;

#[derive(Debug, Clone, Copy)]
struct Wall {
    origin: [f64; 2],
    along: [f64; 2],
    length: f64,
}

impl Wall {
    fn inward(&self) -> [f64; 2] {
        [-self.along[1], self.along[0]]
    }

    fn point(&self, s: f64, d: f64) -> [f64; 2] {
        let n = self.inward();
        [
            self.origin[0] + self.along[0] * s + n[0] * d,
            self.origin[1] + self.along[1] * s + n[1] * d,
        ]
    }

    /// A box spanning [s0, s1] along the wall, [d0, d1] into the room, [z0, z1] in height.
    #[allow(clippy::too_many_arguments)]
    fn cuboid(&self, s: [f64; 2], d: [f64; 2], z: [f64; 2], material: Material) -> Object {
        let c = self.point(0.5 * (s[0] + s[1]), 0.5 * (d[0] + d[1]));
        let yaw = self.along[1].atan2(self.along[0]);
        Object {
            shape: Shape::Cuboid {
                world_from_local: Isometry3::from_parts(
                    Translation3::new(c[0], c[1], 0.5 * (z[0] + z[1])),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                ),
                half: Vector3::new(
                    0.5 * (s[1] - s[0]).abs(),
                    0.5 * (d[1] - d[0]).abs(),
                    0.5 * (z[1] - z[0]).abs(),
                ),
            },
            material,
            class: ObjectClass::Static,
        }
    }
}

fn textured(
    rng: &mut Rng,
    palette: [[f32; 3]; 4],
    contrast: f32,
    scales: [f64; 3],
    temperature: f64,
) -> Material {
    let mut p = palette;
    p.rotate_left(rng.below(4));
    let b = palette[rng.below(4)];
    let shade = rng.range(0.75, 1.0) as f32;
    Material::new(
        Texture {
            seed: rng.next_u64(),
            base: [b[0] * shade, b[1] * shade, b[2] * shade],
            palette: p,
            contrast,
            scales,
            density: 0.72,
        },
        temperature,
    )
}

const FURNITURE_SCALES: [f64; 3] = [0.45, 0.16, 0.055];

fn furniture(rng: &mut Rng, palette: [[f32; 3]; 4]) -> Material {
    let temp = rng.range(21.0, 23.0);
    textured(rng, palette, 0.8, FURNITURE_SCALES, temp)
}

/// Items standing on a horizontal surface from s0 to s1, depth d0..d1, at height z.
fn items_on(
    rng: &mut Rng,
    wall: &Wall,
    s: [f64; 2],
    d: [f64; 2],
    z: f64,
    max_h: f64,
    out: &mut Vec<Object>,
) {
    let mut x = s[0] + rng.range(0.02, 0.12);
    while x < s[1] - 0.08 {
        let w = rng.range(0.08, 0.4).min(s[1] - x - 0.02);
        if w < 0.05 {
            break;
        }
        let depth = rng.range(0.12, (d[1] - d[0]) * 0.95).max(0.1);
        let h = rng.range(0.08, max_h);
        let palette = if rng.uniform() < 0.5 {
            palettes::BRIGHT
        } else {
            palettes::CARDBOARD
        };
        let m = furniture(rng, palette);
        out.push(wall.cuboid(
            [x, x + w],
            [d[0] + 0.01, d[0] + 0.01 + depth],
            [z, z + h],
            m,
        ));
        x += w + rng.range(0.03, 0.25);
    }
}

fn shelf(rng: &mut Rng, wall: &Wall, s: [f64; 2], out: &mut Vec<Object>) {
    let depth = rng.range(0.32, 0.45);
    let height = rng.range(1.6, 2.1);
    let m = furniture(rng, palettes::WOOD);
    let t = 0.025;
    out.push(wall.cuboid([s[0], s[0] + t], [0.0, depth], [0.0, height], m));
    out.push(wall.cuboid([s[1] - t, s[1]], [0.0, depth], [0.0, height], m));
    out.push(wall.cuboid(
        [s[0] + t, s[1] - t],
        [0.0, 0.012],
        [0.0, height],
        furniture(rng, palettes::WOOD),
    ));
    let boards = 3 + rng.below(3);
    for k in 0..=boards {
        let z = 0.05 + (height - 0.08) * k as f64 / boards as f64;
        out.push(wall.cuboid([s[0] + t, s[1] - t], [0.012, depth], [z, z + t], m));
        if k < boards {
            let gap = (height - 0.08) / boards as f64 - t - 0.02;
            items_on(
                rng,
                wall,
                [s[0] + t, s[1] - t],
                [0.012, depth],
                z + t,
                gap.max(0.1),
                out,
            );
        }
    }
}

fn table(rng: &mut Rng, wall: &Wall, s: [f64; 2], d: [f64; 2], out: &mut Vec<Object>) {
    let h = rng.range(0.72, 0.76);
    let m = furniture(rng, palettes::WOOD);
    out.push(wall.cuboid(s, d, [h - 0.03, h], m));
    let leg = furniture(rng, palettes::PAINTED);
    for (a, b) in [
        (s[0] + 0.03, d[0] + 0.03),
        (s[1] - 0.08, d[0] + 0.03),
        (s[0] + 0.03, d[1] - 0.08),
        (s[1] - 0.08, d[1] - 0.08),
    ] {
        out.push(wall.cuboid([a, a + 0.05], [b, b + 0.05], [0.0, h - 0.03], leg));
    }
    items_on(rng, wall, s, [d[0] + 0.05, d[1] - 0.1], h, 0.3, out);
}

fn cabinet(rng: &mut Rng, wall: &Wall, s: [f64; 2], out: &mut Vec<Object>) {
    let depth = rng.range(0.4, 0.55);
    let h = rng.range(0.7, 1.1);
    out.push(wall.cuboid(s, [0.0, depth], [0.0, h], furniture(rng, palettes::PAINTED)));
    items_on(rng, wall, s, [0.0, depth], h, 0.35, out);
}

fn boxes(rng: &mut Rng, wall: &Wall, s: [f64; 2], out: &mut Vec<Object>) {
    let mut z = 0.0;
    let (mut a, mut b) = (s[0], s[1]);
    for _ in 0..(1 + rng.below(3)) {
        let depth = rng.range(0.3, 0.6);
        let h = rng.range(0.25, 0.5);
        out.push(wall.cuboid(
            [a, b],
            [0.02, 0.02 + depth],
            [z, z + h],
            furniture(rng, palettes::CARDBOARD),
        ));
        z += h;
        let shrink = rng.range(0.03, 0.1);
        a += shrink;
        b -= rng.range(0.03, 0.1);
        if b - a < 0.2 {
            break;
        }
    }
}

fn plant(rng: &mut Rng, wall: &Wall, s: [f64; 2], out: &mut Vec<Object>) {
    let c = 0.5 * (s[0] + s[1]);
    out.push(wall.cuboid(
        [c - 0.16, c + 0.16],
        [0.1, 0.42],
        [0.0, 0.38],
        furniture(rng, palettes::PAINTED),
    ));
    let p = wall.point(c, 0.26);
    let leaves = [
        [0.15, 0.45, 0.12],
        [0.3, 0.6, 0.2],
        [0.1, 0.3, 0.08],
        [0.45, 0.55, 0.25],
    ];
    let temp = rng.range(20.5, 21.5);
    let m = textured(rng, leaves, 0.9, [0.2, 0.07, 0.025], temp);
    out.push(Object {
        shape: Shape::Ellipsoid {
            world_from_local: Isometry3::from_parts(
                Translation3::new(p[0], p[1], 0.38 + 0.35),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.range(0.0, 3.0)),
            ),
            radii: Vector3::new(0.3, 0.26, 0.38),
        },
        material: m,
        class: ObjectClass::Static,
    });
}

fn poster(rng: &mut Rng, wall: &Wall, s: [f64; 2], z0: f64, out: &mut Vec<Object>) {
    let w = (s[1] - s[0]).min(rng.range(0.4, 1.0));
    if w < 0.3 {
        return;
    }
    let a = s[0] + rng.range(0.0, (s[1] - s[0] - w).max(0.0));
    let h = rng.range(0.4, 0.8).min(2.7 - z0);
    let temp = rng.range(21.5, 22.5);
    let m = textured(rng, palettes::BRIGHT, 0.95, [0.25, 0.08, 0.03], temp);
    out.push(wall.cuboid([a, a + w], [0.0, 0.008], [z0, z0 + h], m));
}

/// Build a room.
pub fn build_room(spec: &RoomSpec, seed: u64) -> Layout {
    let mut rng = Rng::new(seed, 0x100);
    let [w, d, h] = spec.size;
    let mut objects = Vec::new();
    let wall_tex = textured(&mut rng, palettes::WALL, 0.55, [1.0, 0.35, 0.12], 22.0);
    objects.push(Object {
        shape: Shape::Room {
            min: Point3::origin(),
            max: Point3::new(w, d, h),
        },
        material: wall_tex,
        class: ObjectClass::Static,
    });
    // Floor and ceiling: faces of the room with their own materials.
    let floor = textured(&mut rng, palettes::FLOOR, 0.7, [0.8, 0.3, 0.1], 21.0);
    let ceiling = textured(&mut rng, palettes::WALL, 0.4, [1.2, 0.4, 0.15], 23.5);
    let walls = [
        Wall {
            origin: [0.0, 0.0],
            along: [1.0, 0.0],
            length: w,
        },
        Wall {
            origin: [w, 0.0],
            along: [0.0, 1.0],
            length: d,
        },
        Wall {
            origin: [w, d],
            along: [-1.0, 0.0],
            length: w,
        },
        Wall {
            origin: [0.0, d],
            along: [0.0, -1.0],
            length: d,
        },
    ];
    // Reserved slots: the radiator in the middle of the north wall (index 2), a door on the
    // west wall (index 3).
    let radiator_slot = [0.5 * w - 1.1, 0.5 * w - 0.1];
    let door_slot = [0.5 * d - 0.5, 0.5 * d + 0.5];
    let meeting = spec.meeting_table.map(|x| [w - x - 0.9, w - x + 0.9]);
    let mut monitor_placed = false;
    for (k, wall) in walls.iter().enumerate() {
        let mut s = 0.75;
        while s < wall.length - 0.3 {
            let reserved = match k {
                2 => Some(radiator_slot),
                3 => Some(door_slot),
                _ => None,
            };
            if let Some([a, b]) = reserved {
                if s + 0.3 > a && s < b {
                    s = b + 0.05;
                    continue;
                }
            }
            let room_left = wall.length - s - 0.05;
            let limit = reserved
                .filter(|[a, _]| *a > s)
                .map(|[a, _]| a - s - 0.05)
                .unwrap_or(room_left)
                .min(room_left);
            if limit < 0.35 {
                s += 0.3;
                continue;
            }
            let width = rng.range(0.5, 1.6).min(limit);
            let seg = [s, s + width];
            let low_top = match rng.below(6) {
                0 | 1 if width > 0.6 => {
                    shelf(&mut rng, wall, seg, &mut objects);
                    false
                }
                2 if width > 0.8 => {
                    let depth = rng.range(0.6, FURNITURE_DEPTH);
                    table(&mut rng, wall, seg, [0.0, depth], &mut objects);
                    if k == 2 && !monitor_placed {
                        monitor_placed = true;
                        monitor(&mut rng, wall, seg, spec.warm_distractors, &mut objects);
                    }
                    true
                }
                3 => {
                    cabinet(&mut rng, wall, seg, &mut objects);
                    true
                }
                4 if width < 0.9 => {
                    plant(&mut rng, wall, seg, &mut objects);
                    true
                }
                _ => {
                    boxes(&mut rng, wall, seg, &mut objects);
                    true
                }
            };
            if low_top && rng.uniform() < 0.8 {
                let z0 = rng.range(1.3, 1.7);
                poster(&mut rng, wall, seg, z0, &mut objects);
            }
            s += width + rng.range(0.05, 0.5);
        }
        // Posters above reserved slots.
        if k == 2 {
            poster(&mut rng, wall, radiator_slot, 1.2, &mut objects);
        }
    }
    // Radiator under the north wall's poster.
    let north = walls[2];
    let radiator_temp = if spec.warm_distractors { 48.0 } else { 21.5 };
    let mut rad = textured(
        &mut rng,
        palettes::PAINTED,
        0.5,
        [0.3, 0.1, 0.04],
        radiator_temp,
    );
    rad.temp_variation = 1.0;
    objects.push(north.cuboid(
        [radiator_slot[0] + 0.1, radiator_slot[1] - 0.1],
        [0.04, 0.14],
        [0.15, 0.75],
        rad,
    ));
    // Door on the west wall.
    let west = walls[3];
    let door = furniture(&mut rng, palettes::WOOD);
    objects.push(west.cuboid(
        [door_slot[0] + 0.05, door_slot[1] - 0.05],
        [0.0, 0.03],
        [0.0, 2.05],
        door,
    ));
    if spec.warm_distractors {
        // A desk lamp near the radiator (hot shade).
        let p = north.point(radiator_slot[1] + 0.4, 0.35);
        let mut shade = furniture(&mut rng, palettes::PAINTED);
        shade.temperature = 40.0;
        objects.push(Object {
            shape: Shape::Sphere {
                center: Point3::new(p[0], p[1], 1.0),
                radius: 0.12,
            },
            material: shade,
            class: ObjectClass::Static,
        });
    }
    let mut seats = Vec::new();
    if let Some(seg) = meeting {
        // A table 1 m in front of the north wall, chairs behind it facing south.
        let table_d = [1.0, 1.8];
        table(&mut rng, &north, seg, table_d, &mut objects);
        for k in 0..2 {
            let c = seg[0] + 0.45 + 0.9 * k as f64;
            let m = furniture(&mut rng, palettes::PAINTED);
            let seat_h = 0.46;
            objects.push(north.cuboid(
                [c - 0.22, c + 0.22],
                [0.35, 0.8],
                [seat_h - 0.04, seat_h],
                m,
            ));
            objects.push(north.cuboid(
                [c - 0.22, c + 0.22],
                [0.3, 0.35],
                [seat_h, seat_h + 0.45],
                m,
            ));
            for (a, b) in [
                (c - 0.2, 0.37),
                (c + 0.17, 0.37),
                (c - 0.2, 0.75),
                (c + 0.17, 0.75),
            ] {
                objects.push(north.cuboid([a, a + 0.03], [b, b + 0.03], [0.0, seat_h - 0.04], m));
            }
            let p = north.point(c, 0.55);
            seats.push(Seat {
                position: p,
                heading: -std::f64::consts::FRAC_PI_2,
                height: seat_h,
            });
        }
    }
    // Light from above (ceiling lamps) and two softer side directions (windows, reflections).
    let lights = [
        (Vector3::new(0.1, 0.2, 1.0), 0.45),
        (Vector3::new(1.0, -0.6, 0.4), 0.25),
        (Vector3::new(-0.7, -0.8, 0.3), 0.2),
    ]
    .iter()
    .map(|(v, power)| Light {
        direction: v.normalize(),
        power: *power,
    })
    .collect();
    Layout {
        objects,
        lights,
        ambient: 0.55,
        room_faces: [floor, ceiling],
        seats,
    }
}

fn monitor(rng: &mut Rng, wall: &Wall, seg: [f64; 2], warm: bool, out: &mut Vec<Object>) {
    let c = 0.5 * (seg[0] + seg[1]);
    let temp = if warm { 33.0 } else { 23.0 };
    let mut screen = furniture(rng, palettes::PAINTED);
    screen.temperature = temp;
    screen.temp_variation = 0.3;
    let z = 0.74;
    out.push(wall.cuboid([c - 0.05, c + 0.05], [0.15, 0.25], [z, z + 0.12], screen));
    out.push(wall.cuboid(
        [c - 0.28, c + 0.28],
        [0.24, 0.28],
        [z + 0.1, z + 0.44],
        screen,
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn furniture_stays_along_the_walls() {
        let spec = RoomSpec {
            size: [8.0, 6.0, 3.0],
            warm_distractors: true,
            meeting_table: None,
        };
        let layout = build_room(&spec, 4);
        assert!(
            layout.objects.len() > 40,
            "{} objects",
            layout.objects.len()
        );
        let margin = FURNITURE_DEPTH + 0.05;
        for o in &layout.objects[1..] {
            let (c, _) = o.shape.bounds().unwrap();
            let near_wall =
                c.x < margin || c.y < margin || c.x > 8.0 - margin || c.y > 6.0 - margin;
            assert!(near_wall, "object in the middle of the room: {c:?}");
            assert!(c.z > 0.0 && c.z < 3.0);
        }
        assert_eq!(build_room(&spec, 4), layout);
        assert_ne!(build_room(&spec, 5), layout);
    }
}

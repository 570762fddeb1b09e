//! The synthetic world of a sequence: presets, the rig, the room, people, the camera path,
//! per-stream timestamps, and the rendering of one frame in all three cameras.
//!
//! Streams are not synchronised: the depth stream runs at `fps` from `start`; colour and thermal
//! images are taken `rgb_offset` and `thermal_offset` seconds later, each timestamp with a
//! uniform jitter of ±`jitter`. Each camera is rendered at its own timestamp, from its own pose
//! (`world_from_depth(t) · depth_from_cam` with the rig's extrinsics) with the people where
//! they are at that instant. Ground truth (`groundtruth.txt`, masks, person geometry,
//! registered renders) refers to the depth camera at the depth timestamp.

use crate::layout::{build_room, Layout, RoomSpec};
use crate::motion::{CameraPath, Motion};
use crate::people::{Behaviour, PersonGeometry, PersonSpec, Stadium};
use crate::render::{CameraRender, Channels, RayTable, NO_OBJECT};
use crate::rng::{hash2, hash3, unit, Rng};
use crate::scene::Scene;
use crate::sensor::{
    colour_image, grey_image, measured_temperatures, radiometric_image, temperature_span,
    true_depth_mm, AgcState, DepthModel, ThermalMapping,
};
use crate::{Result, SynthError};
use nalgebra::Point3;
use rdh_core::image::{DepthMmImage, GrayImage, RgbImage};
use rdh_core::{
    Distortion, PinholeCamera, Pose, Rig, ThermalCamera, ThermalEncoding, ThermalImage,
    ThermalPolarity,
};
use std::f64::consts::FRAC_PI_2;

/// Motion and people presets, after the TUM RGB-D benchmark's dynamic sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// No people; gentle handheld translation.
    Static,
    /// Three slow walkers 0.9-1.7 m in front of the camera, together covering about a sixth of
    /// the image on average and up to a third (as TUM's walking_xyz); the camera translates
    /// along its axes.
    WalkingXyz,
    /// The walkers of `WalkingXyz`; the camera moves on a half sphere.
    WalkingHalfsphere,
    /// The walkers of `WalkingXyz`; the camera rotates about its axes.
    WalkingRpy,
    /// Two people sitting at a table and gesturing; the camera translates.
    Sitting,
    /// A closed path of more than 20 m around a larger room, walked once and then
    /// [`LOOP_OVERLAP`] metres on past the start; one walker and one standing person.
    Loop,
    /// Two walkers and warm objects (radiator 48 °C, monitor 33 °C, lamp 40 °C).
    WarmDistractors,
    /// Four people walking close to the camera, covering 30–50 % of the image.
    Crowded,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 8] = [
        Preset::Static,
        Preset::WalkingXyz,
        Preset::WalkingHalfsphere,
        Preset::WalkingRpy,
        Preset::Sitting,
        Preset::Loop,
        Preset::WarmDistractors,
        Preset::Crowded,
    ];

    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            Preset::Static => "static",
            Preset::WalkingXyz => "walking_xyz",
            Preset::WalkingHalfsphere => "walking_halfsphere",
            Preset::WalkingRpy => "walking_rpy",
            Preset::Sitting => "sitting",
            Preset::Loop => "loop",
            Preset::WarmDistractors => "warm_distractors",
            Preset::Crowded => "crowded",
        }
    }

    /// Parse a command-line name.
    pub fn parse(name: &str) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The default number of people.
    pub fn default_people(&self) -> usize {
        match self {
            Preset::Static => 0,
            Preset::WalkingXyz | Preset::WalkingHalfsphere | Preset::WalkingRpy => 3,
            Preset::Crowded => 4,
            _ => 2,
        }
    }
}

/// Which rig to render with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RigChoice {
    /// The paper's Kinect V2 + FLIR T1040: a narrow thermal view (26° x 20°).
    Paper,
    /// The paper's rig with a wide thermal lens (fx = fy = 640 px on 1024x768, barrel
    /// distortion), covering most of the depth camera's view.
    WideThermal,
}

impl RigChoice {
    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            RigChoice::Paper => "paper",
            RigChoice::WideThermal => "wide_thermal",
        }
    }
}

/// What the synthetic thermal camera writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ThermalOutput {
    /// 8-bit grey over the fixed range `thermal_range` (the paper's camera).
    #[default]
    Fixed8,
    /// 8-bit grey with automatic gain: each frame stretched over its own (smoothed) range.
    Auto8,
    /// 16-bit radiometric counts, 0.01 K each (FLIR TemperatureLinear, high resolution).
    Radiometric16,
}

impl ThermalOutput {
    fn is_default(&self) -> bool {
        *self == ThermalOutput::Fixed8
    }
}

/// Kelvin per count of the synthetic radiometric output.
pub const RADIOMETRIC_KELVIN_PER_COUNT: f64 = 0.01;

/// Frame-to-frame smoothing of the synthetic automatic gain (weight of the previous range).
pub const AGC_SMOOTHING: f64 = 0.7;

/// The room temperature the layout's surfaces are built for, °C (walls 22, floor 21, ceiling
/// 23.5, furniture 21–23).
pub const LAYOUT_ROOM_TEMPERATURE: f64 = 22.0;

/// Surfaces at or above this temperature (°C) are heat sources with their own temperature
/// (the warm distractors' 48 °C radiator and 40 °C lamp) and do not follow the room.
pub const HEAT_SOURCE: f64 = 38.0;

/// Change of mean skin temperature per kelvin of room temperature (a modelling choice: skin
/// runs about 31.5–32.5 °C in cool rooms and 34.5–35.5 °C in warm ones).
pub const SKIN_PER_ROOM_KELVIN: f64 = 0.3;

/// Move the room and its people from [`LAYOUT_ROOM_TEMPERATURE`] to `room` °C: every
/// surface below [`HEAT_SOURCE`] shifts by the difference, skin by
/// [`SKIN_PER_ROOM_KELVIN`] of it, and clothing keeps its share `f` of the skin-to-room
/// difference (`t_cl = t_room + f (t_skin - t_room)`, the series-resistance picture of the
/// clothing surface in ISO 7730's comfort model).
pub fn move_room_temperature(layout: &mut Layout, people: &mut [PersonSpec], room: f64) {
    let d = room - LAYOUT_ROOM_TEMPERATURE;
    let shift = |t: &mut f64| {
        if *t < HEAT_SOURCE {
            *t += d;
        }
    };
    for o in &mut layout.objects {
        shift(&mut o.material.temperature);
    }
    for m in &mut layout.room_faces {
        shift(&mut m.temperature);
    }
    let a0 = LAYOUT_ROOM_TEMPERATURE;
    for p in people {
        let skin0 = p.skin.temperature;
        let skin = skin0 + SKIN_PER_ROOM_KELVIN * d;
        for cloth in [&mut p.shirt, &mut p.trousers] {
            let f = ((cloth.temperature - a0) / (skin0 - a0)).clamp(0.0, 1.0);
            cloth.temperature = room + f * (skin - room);
        }
        p.skin.temperature = skin;
    }
}

/// The true rig at full resolution: geometry of `choice`, the thermal mapping given.
pub fn true_rig(choice: RigChoice, thermal_range: [f64; 2], polarity: ThermalPolarity) -> Rig {
    let mut rig = Rig::paper();
    if let Some(t) = rig.thermal.as_mut() {
        if choice == RigChoice::WideThermal {
            t.camera = PinholeCamera::new(
                1024,
                768,
                [640.0, 640.0, 514.2, 381.9],
                Distortion::from_array([-0.28, 0.09, 0.0, 0.0, 0.0]),
            );
        }
        t.temp_min = thermal_range[0];
        t.temp_max = thermal_range[1];
        t.polarity = polarity;
    }
    rig
}

/// The rig with every camera scaled by `scale` (see [`PinholeCamera::scaled`]).
pub fn scaled_rig(rig: &Rig, scale: f64) -> Rig {
    let mut r = *rig;
    r.depth = rig.depth.scaled(scale);
    r.rgb = rig.rgb.scaled(scale);
    if let Some(t) = r.thermal.as_mut() {
        t.camera = t.camera.scaled(scale);
    }
    r
}

/// Stream timing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Frames per second of every stream.
    pub fps: f64,
    /// Timestamp of the first depth frame, seconds.
    pub start: f64,
    /// Colour image delay after the depth image, seconds.
    pub rgb_offset: f64,
    /// Thermal image delay after the depth image, seconds.
    pub thermal_offset: f64,
    /// Uniform timestamp jitter (±), seconds.
    pub jitter: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            fps: 30.0,
            start: 1_700_000_000.0,
            rgb_offset: 0.004,
            thermal_offset: -0.007,
            jitter: 0.0015,
        }
    }
}

impl Timing {
    /// All streams at the same instants, no jitter.
    pub fn synchronous() -> Timing {
        Timing {
            rgb_offset: 0.0,
            thermal_offset: 0.0,
            jitter: 0.0,
            ..Timing::default()
        }
    }
}

/// Everything that defines a synthetic sequence.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SequenceConfig {
    /// Motion and people.
    pub preset: Preset,
    /// Number of frames per stream.
    pub frames: usize,
    /// Seed of everything random.
    pub seed: u64,
    /// Image scale (1 = the cameras' full resolution).
    pub scale: f64,
    /// Rig.
    pub rig: RigChoice,
    /// Rate multiplier of the camera motion (not of the loop, which always closes at the end).
    pub speed: f64,
    /// Number of people (default: the preset's), at most 4.
    pub people: Option<usize>,
    /// Stream timing.
    pub timing: Timing,
    /// Thermal mapping range (°C at grey ends), see [`crate::sensor`].
    pub thermal_range: [f64; 2],
    /// Thermal polarity.
    #[serde(skip)]
    pub polarity: ThermalPolarity,
    /// Thermal optics blur, σ in full-resolution pixels.
    pub thermal_blur: f64,
    /// Thermal noise (NETD), °C.
    pub thermal_noise: f64,
    /// Depth model.
    pub depth: DepthModel,
    /// What the thermal camera writes (default 8-bit over the fixed range).
    #[serde(skip_serializing_if = "ThermalOutput::is_default")]
    pub thermal_output: ThermalOutput,
    /// Room temperature, °C (default: the layout's own, [`LAYOUT_ROOM_TEMPERATURE`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub room_temperature: Option<f64>,
}

/// Metres the loop preset walks past its start into a second lap, so that the keyframes of the
/// return see the start's places for several metres (loop detection needs several consecutive
/// keyframes to agree on a place).
pub const LOOP_OVERLAP: f64 = 5.0;

/// The default thermal range: black-hot over 20–36 °C puts skin (34 °C) at grey 32 and
/// clothing (30.5–32 °C) at grey 64–88, inside the paper's person band [22, 95].
pub const DEFAULT_THERMAL_RANGE: [f64; 2] = [20.0, 36.0];

impl Default for SequenceConfig {
    fn default() -> Self {
        SequenceConfig {
            preset: Preset::WalkingXyz,
            frames: 300,
            seed: 1,
            scale: 1.0,
            rig: RigChoice::Paper,
            speed: 1.0,
            people: None,
            timing: Timing::default(),
            thermal_range: DEFAULT_THERMAL_RANGE,
            polarity: ThermalPolarity::BlackHot,
            thermal_blur: 0.9,
            thermal_noise: 0.05,
            depth: DepthModel::default(),
            thermal_output: ThermalOutput::Fixed8,
            room_temperature: None,
        }
    }
}

impl SequenceConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(SynthError::Config(m));
        if self.frames == 0 {
            return bad("frames must be at least 1".into());
        }
        if !(self.scale > 0.04 && self.scale <= 2.0) {
            return bad(format!("scale {} must be in (0.04, 2]", self.scale));
        }
        if !(self.speed > 0.0 && self.speed <= 10.0) {
            return bad(format!("speed {} must be in (0, 10]", self.speed));
        }
        if self.people.is_some_and(|n| n > 4) {
            return bad("at most 4 people".into());
        }
        let [a, b] = self.thermal_range;
        if !(a.is_finite() && b.is_finite() && b > a) {
            return bad(format!("thermal range {a}..{b} must be increasing"));
        }
        if let Some(t) = self.room_temperature {
            if !(t.is_finite() && (0.0..=35.0).contains(&t)) {
                return bad(format!("room temperature {t} °C must be in 0..=35"));
            }
        }
        if !(self.timing.fps > 0.0 && self.timing.fps <= 200.0) {
            return bad(format!("fps {} must be in (0, 200]", self.timing.fps));
        }
        if self.timing.jitter.abs() * 2.0 >= 1.0 / self.timing.fps {
            return bad("jitter must be below half a frame period".into());
        }
        Ok(())
    }
}

/// The timestamps of one frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FrameStamps {
    /// Depth image, seconds.
    pub depth: f64,
    /// Colour image.
    pub rgb: f64,
    /// Thermal image.
    pub thermal: f64,
}

/// The world of one sequence.
#[derive(Debug, Clone)]
pub struct World {
    /// The configuration.
    pub config: SequenceConfig,
    /// The true rig at the rendered resolution.
    pub rig: Rig,
    /// The room.
    pub layout: Layout,
    /// The people.
    pub people: Vec<PersonSpec>,
    /// The depth camera's path.
    pub path: CameraPath,
    /// Ray tables of the depth, colour and thermal cameras.
    pub rays: [RayTable; 3],
    stamps: Vec<FrameStamps>,
    thermal: ThermalCamera,
}

/// A noise-free render of one frame in all cameras.
#[derive(Debug, Clone)]
pub struct FrameRender {
    /// Frame index.
    pub index: usize,
    /// Timestamps.
    pub stamps: FrameStamps,
    /// Depth camera at the depth timestamp, all channels (colour and temperature of the
    /// surface each depth pixel sees).
    pub depth: CameraRender,
    /// Colour camera at its timestamp.
    pub rgb: CameraRender,
    /// Thermal camera at its timestamp.
    pub thermal: CameraRender,
    /// Per depth pixel: the surface point is seen by the colour camera (in its image and not
    /// occluded), at the depth timestamp.
    pub rgb_visible: Vec<bool>,
    /// Per depth pixel: seen by the thermal camera.
    pub thermal_visible: Vec<bool>,
    /// The people at the depth timestamp.
    pub people: Vec<PersonGeometry>,
}

/// The images of one frame as written to the sequence folder.
#[derive(Debug, Clone)]
pub struct FrameImages {
    /// Colour camera image.
    pub rgb: RgbImage,
    /// Depth, millimetres, with the sensor model.
    pub depth: DepthMmImage,
    /// Noise-free depth, millimetres (no range limits).
    pub depth_true: DepthMmImage,
    /// Thermal image (8-bit grey, or 16-bit counts with radiometric output).
    pub thermal: ThermalImage,
    /// True person mask in the depth frame (255 = person).
    pub mask: GrayImage,
    /// Noise-free colour of the surface each depth pixel sees (0 where invalid).
    pub registered_rgb: RgbImage,
    /// 255 where `registered_rgb` is valid (the point is visible to the colour camera).
    pub registered_rgb_valid: GrayImage,
    /// Noise-free, blur-free thermal grey value of each depth pixel's surface (0 where invalid).
    pub registered_thermal: GrayImage,
    /// 255 where `registered_thermal` is valid.
    pub registered_thermal_valid: GrayImage,
}

/// Walking speeds in m/s: brisk, and the slow pace of TUM's walking_* people, which stay in
/// view long enough for a tracker without a mask to take their features for scenery.
const BRISK_WALK: [f64; 2] = [1.0, 1.35];
const SLOW_WALK: [f64; 2] = [0.4, 0.7];

fn walker(
    rng: &mut Rng,
    id: u8,
    center: [f64; 2],
    half_length: f64,
    radius: f64,
    speed: [f64; 2],
) -> PersonSpec {
    let path = Stadium {
        center,
        direction: rng.range(-0.15, 0.15),
        half_length,
        radius,
    };
    let speed = rng.range(speed[0], speed[1]);
    let start = rng.range(0.0, path.perimeter());
    PersonSpec::random(id, Behaviour::Walk { path, speed, start }, rng)
}

impl World {
    /// Build the world of a configuration.
    pub fn new(config: &SequenceConfig) -> Result<World> {
        config.validate()?;
        let mut full = true_rig(config.rig, config.thermal_range, config.polarity);
        if config.thermal_output == ThermalOutput::Radiometric16 {
            if let Some(t) = full.thermal.as_mut() {
                t.encoding = ThermalEncoding::Radiometric16 {
                    kelvin_per_count: RADIOMETRIC_KELVIN_PER_COUNT,
                    kelvin_offset: 0.0,
                };
            }
        }
        let rig = scaled_rig(&full, config.scale);
        let Some(thermal) = rig.thermal else {
            return Err(SynthError::Config("the rig has no thermal camera".into()));
        };
        let preset = config.preset;
        let is_loop = preset == Preset::Loop;
        // The walk (the loop and its overlap) ends at the last frame's timestamp.
        let duration = if is_loop {
            config.frames.saturating_sub(1) as f64 / config.timing.fps
        } else {
            config.frames as f64 / config.timing.fps
        };
        let size = if is_loop {
            [10.0, 8.0, 3.0]
        } else {
            [8.0, 6.0, 3.0]
        };
        let mut layout = build_room(
            &RoomSpec {
                size,
                warm_distractors: preset == Preset::WarmDistractors,
                meeting_table: (preset == Preset::Sitting).then_some(4.0),
            },
            config.seed,
        );
        let mut rng = Rng::new(config.seed, 0x300);
        let n_people = config.people.unwrap_or(preset.default_people());
        let mut people = Vec::new();
        for k in 0..n_people {
            let id = (k + 1) as u8;
            let person = match preset {
                Preset::Sitting if k < layout.seats.len() => {
                    let s = layout.seats[k];
                    PersonSpec::random(
                        id,
                        Behaviour::Sit {
                            position: s.position,
                            heading: s.heading,
                            seat: s.height,
                        },
                        &mut rng,
                    )
                }
                Preset::Loop if k == 1 => PersonSpec::random(
                    id,
                    Behaviour::Stand {
                        position: [9.0, 4.0 + rng.range(-0.5, 0.5)],
                        heading: std::f64::consts::PI,
                    },
                    &mut rng,
                ),
                Preset::Loop => {
                    // Between the camera's path and the north wall's furniture.
                    let y = 8.0 - 1.0;
                    walker(
                        &mut rng,
                        id,
                        [5.0 + 0.8 * k as f64, y],
                        2.0,
                        0.15,
                        BRISK_WALK,
                    )
                }
                Preset::Crowded => {
                    let y = 2.9 + 0.3 * k as f64 + rng.range(-0.1, 0.1);
                    let x = 4.0 + rng.range(-0.3, 0.3);
                    let half = rng.range(0.5, 0.9);
                    walker(&mut rng, id, [x, y], half, 0.3, BRISK_WALK)
                }
                Preset::WalkingXyz | Preset::WalkingHalfsphere | Preset::WalkingRpy => {
                    // As in TUM's walking_* sequences, the walkers pass close in front of the
                    // camera and stay in its view for long stretches.
                    // Paths 0.85-1.65 m ahead of the camera's base; the camera comes up to
                    // 0.25 m closer, so a walker's body stays at least ~0.4 m from it.
                    let y =
                        2.85 + 0.4 * (k % 2) as f64 + rng.range(-0.1, 0.1) + 0.25 * (k / 2) as f64;
                    let half = rng.range(0.6, 0.9);
                    let x = 4.0 + rng.range(-0.3, 0.3);
                    walker(&mut rng, id, [x, y], half, 0.15, SLOW_WALK)
                }
                _ => {
                    let y =
                        3.6 + 0.6 * (k % 2) as f64 + rng.range(-0.15, 0.15) + 0.2 * (k / 2) as f64;
                    let half = rng.range(1.5, 2.3);
                    let x = 4.0 + rng.range(-0.5, 0.5);
                    walker(&mut rng, id, [x, y], half, 0.45, BRISK_WALK)
                }
            };
            people.push(person);
        }
        if let Some(room) = config.room_temperature {
            move_room_temperature(&mut layout, &mut people, room);
        }
        let base = Point3::new(4.0, 1.8, 1.35);
        let north = FRAC_PI_2;
        let motion = match preset {
            Preset::Static => Motion::Xyz {
                amplitude: [0.2, 0.15, 0.08],
            },
            Preset::WalkingXyz | Preset::Sitting | Preset::WarmDistractors | Preset::Crowded => {
                Motion::Xyz {
                    amplitude: [0.35, 0.25, 0.15],
                }
            }
            Preset::WalkingHalfsphere => Motion::Halfsphere { radius: 0.45 },
            Preset::WalkingRpy => Motion::Rpy {
                amplitude: [0.45, 0.15, 0.25],
            },
            Preset::Loop => Motion::Loop {
                center: [5.0, 4.0],
                half: [3.4, 2.4],
                corner: 1.0,
                outward: 0.95,
                overlap: LOOP_OVERLAP,
            },
        };
        let pitch = if is_loop { -0.22 } else { -0.2 };
        let path = CameraPath::new(
            motion,
            base,
            north,
            pitch,
            config.speed,
            duration,
            config.seed,
        );
        let rays = std::thread::scope(|s| {
            let d = s.spawn(|| RayTable::new(&rig.depth));
            let c = RayTable::new(&rig.rgb);
            let t = RayTable::new(&thermal.camera);
            (d.join(), c, t)
        });
        let depth_rays = rays
            .0
            .map_err(|_| SynthError::Config("ray table thread failed".into()))?;
        let timing = config.timing;
        let stamps = (0..config.frames)
            .map(|i| {
                let t = timing.start + i as f64 / timing.fps;
                let j = |k: i64| {
                    timing.jitter * (2.0 * unit(hash3(config.seed, 0x400, i as i64, k)) - 1.0)
                };
                // Rounded to microseconds: the files store six decimals.
                let r = |x: f64| (x * 1e6).round() / 1e6;
                FrameStamps {
                    depth: r(t + j(0)),
                    rgb: r(t + timing.rgb_offset + j(1)),
                    thermal: r(t + timing.thermal_offset + j(2)),
                }
            })
            .collect();
        Ok(World {
            config: *config,
            rig,
            layout,
            people,
            path,
            rays: [depth_rays, rays.1, rays.2],
            stamps,
            thermal,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// The timestamps of frame `i`.
    pub fn stamps(&self, i: usize) -> FrameStamps {
        self.stamps[i]
    }

    fn local_time(&self, t: f64) -> f64 {
        t - self.config.timing.start
    }

    /// The depth camera's pose at timestamp `t`.
    pub fn world_from_depth(&self, t: f64) -> Pose {
        self.path.world_from_cam(self.local_time(t))
    }

    /// The colour camera's pose at timestamp `t`.
    pub fn world_from_rgb(&self, t: f64) -> Pose {
        self.world_from_depth(t) * self.rig.rgb_from_depth.inverse()
    }

    /// The thermal camera's pose at timestamp `t`.
    pub fn world_from_thermal(&self, t: f64) -> Pose {
        self.world_from_depth(t) * self.thermal.thermal_from_depth.inverse()
    }

    /// The thermal camera of the rig.
    pub fn thermal_camera(&self) -> &ThermalCamera {
        &self.thermal
    }

    /// The thermal mapping.
    pub fn mapping(&self) -> ThermalMapping {
        ThermalMapping {
            polarity: self.thermal.polarity,
            temp_min: self.thermal.temp_min,
            temp_max: self.thermal.temp_max,
        }
    }

    /// The scene (room and people) at timestamp `t`.
    pub fn scene_at(&self, t: f64) -> Scene {
        let lt = self.local_time(t);
        let mut objects = self.layout.objects.clone();
        for p in &self.people {
            objects.extend(p.objects(lt));
        }
        let mut scene = Scene::new(objects, self.layout.lights.clone(), self.layout.ambient);
        scene.room_faces = Some(self.layout.room_faces);
        scene
    }

    /// The people's geometry at timestamp `t`.
    pub fn people_at(&self, t: f64) -> Vec<PersonGeometry> {
        let lt = self.local_time(t);
        self.people.iter().map(|p| p.geometry(lt)).collect()
    }

    /// Render frame `i` in all cameras (noise-free).
    pub fn render_frame(&self, i: usize) -> FrameRender {
        let st = self.stamps[i];
        let scene_d = self.scene_at(st.depth);
        let pose_d = self.world_from_depth(st.depth);
        let [dr, cr, tr] = &self.rays;
        let depth = dr.render(&scene_d, &pose_d, Channels::ALL);
        let rgb = cr.render(
            &self.scene_at(st.rgb),
            &self.world_from_rgb(st.rgb),
            Channels::COLOUR,
        );
        let thermal = tr.render(
            &self.scene_at(st.thermal),
            &self.world_from_thermal(st.thermal),
            Channels::THERMAL,
        );
        let rgb_visible = visibility(&scene_d, &depth, dr, &pose_d, &self.rig.rgb_from_depth, cr);
        let thermal_visible = visibility(
            &scene_d,
            &depth,
            dr,
            &pose_d,
            &self.thermal.thermal_from_depth,
            tr,
        );
        FrameRender {
            index: i,
            stamps: st,
            depth,
            rgb,
            thermal,
            rgb_visible,
            thermal_visible,
            people: self.people_at(st.depth),
        }
    }

    /// The range an automatic-gain camera stretches frame `i` over: the measured span of
    /// every frame up to `i`, smoothed with [`AGC_SMOOTHING`] (renders the thermal view of
    /// those frames).
    pub fn agc_ranges(&self) -> Vec<[f64; 2]> {
        use rayon::prelude::*;
        let spans: Vec<Option<[f64; 2]>> = (0..self.len())
            .into_par_iter()
            .map(|i| {
                let st = self.stamps[i];
                let render = self.rays[2].render(
                    &self.scene_at(st.thermal),
                    &self.world_from_thermal(st.thermal),
                    Channels::THERMAL,
                );
                let temps = self.measured_thermal(&render, i);
                temperature_span(&temps)
            })
            .collect();
        let mut agc = AgcState::new(AGC_SMOOTHING);
        let [lo, hi] = self.config.thermal_range;
        spans
            .into_iter()
            .map(|s| agc.update(s.unwrap_or([lo, hi])))
            .collect()
    }

    fn measured_thermal(&self, render: &CameraRender, i: usize) -> Vec<Option<f64>> {
        let key = hash2(self.config.seed, i as u64);
        measured_temperatures(
            render,
            self.thermal.temp_min,
            self.config.thermal_blur * self.config.scale,
            self.config.thermal_noise,
            key,
        )
    }

    /// The sensor images of a rendered frame. `agc_range`: the range an automatic-gain camera
    /// stretches this frame over ([`World::agc_ranges`]); unused with other outputs.
    pub fn images_with_agc(&self, r: &FrameRender, agc_range: Option<[f64; 2]>) -> FrameImages {
        let temps = self.measured_thermal(&r.thermal, r.index);
        let (w, h) = (r.thermal.width, r.thermal.height);
        let thermal = match self.config.thermal_output {
            ThermalOutput::Fixed8 => ThermalImage::Grey8(grey_image(w, h, &temps, &self.mapping())),
            ThermalOutput::Radiometric16 => ThermalImage::Counts16(radiometric_image(
                w,
                h,
                &temps,
                RADIOMETRIC_KELVIN_PER_COUNT,
                0.0,
            )),
            ThermalOutput::Auto8 => {
                let [temp_min, temp_max] = agc_range.unwrap_or(self.config.thermal_range);
                let mapping = ThermalMapping {
                    temp_min,
                    temp_max,
                    ..self.mapping()
                };
                ThermalImage::Grey8(grey_image(w, h, &temps, &mapping))
            }
        };
        self.images_with_thermal(r, thermal)
    }

    /// The sensor images of a rendered frame (the thermal image with the fixed 8-bit range;
    /// see [`World::images_with_agc`] for the other outputs).
    pub fn images(&self, r: &FrameRender) -> FrameImages {
        let temps = self.measured_thermal(&r.thermal, r.index);
        let (w, h) = (r.thermal.width, r.thermal.height);
        let thermal = ThermalImage::Grey8(grey_image(w, h, &temps, &self.mapping()));
        self.images_with_thermal(r, thermal)
    }

    /// The images of a rendered frame around an already measured thermal image.
    fn images_with_thermal(&self, r: &FrameRender, thermal: ThermalImage) -> FrameImages {
        let key = hash2(self.config.seed, r.index as u64);
        let mapping = self.mapping();
        let d = &r.depth;
        let n = d.width * d.height;
        let mut reg_rgb = RgbImage::new(d.width, d.height, 3);
        let mut reg_rgb_valid = GrayImage::new(d.width, d.height, 1);
        let mut reg_t = GrayImage::new(d.width, d.height, 1);
        let mut reg_t_valid = GrayImage::new(d.width, d.height, 1);
        let mut mask = GrayImage::new(d.width, d.height, 1);
        for i in 0..n {
            let p = &d.pixels[i];
            if p.person > 0 {
                mask.data[i] = 255;
            }
            if r.rgb_visible[i] {
                for c in 0..3 {
                    reg_rgb.data[3 * i + c] = (p.colour[c] * 255.0).round().clamp(0.0, 255.0) as u8;
                }
                reg_rgb_valid.data[i] = 255;
            }
            if r.thermal_visible[i] {
                reg_t.data[i] = mapping.grey(p.temperature as f64);
                reg_t_valid.data[i] = 255;
            }
        }
        FrameImages {
            rgb: colour_image(&r.rgb, key, true),
            depth: self.config.depth.apply(d, key),
            depth_true: true_depth_mm(d),
            thermal,
            mask,
            registered_rgb: reg_rgb,
            registered_rgb_valid: reg_rgb_valid,
            registered_thermal: reg_t,
            registered_thermal_valid: reg_t_valid,
        }
    }
}

/// For each depth pixel, whether its surface point is seen by the target camera
/// (`target_from_depth`): inside the target image and not occluded.
pub fn visibility(
    scene: &Scene,
    depth: &CameraRender,
    depth_rays: &RayTable,
    world_from_depth: &Pose,
    target_from_depth: &Pose,
    target_rays: &RayTable,
) -> Vec<bool> {
    use rayon::prelude::*;
    let world_from_target = world_from_depth * target_from_depth.inverse();
    let candidates = target_rays.candidates(scene, &world_from_target);
    let origin = Point3::from(world_from_target.translation.vector);
    let from_origin = scene.ray_origin(&origin);
    let cam = &target_rays.camera;
    let w = depth.width;
    (0..depth.pixels.len())
        .into_par_iter()
        .map(|i| {
            let p = &depth.pixels[i];
            if p.object == NO_OBJECT {
                return false;
            }
            let Some([a, b]) = depth_rays.ray(i % w, i / w) else {
                return false;
            };
            let z = p.z as f64;
            let p_depth = Point3::new(a * z, b * z, z);
            let p_target = target_from_depth * p_depth;
            let Some(q) = cam.project(&p_target) else {
                return false;
            };
            if !cam.contains(&q) {
                return false;
            }
            let (x, y) = (q.x.round().max(0.0) as usize, q.y.round().max(0.0) as usize);
            let (x, y) = (x.min(cam.width - 1), y.min(cam.height - 1));
            let p_world = world_from_depth * p_depth;
            let dir = p_world - origin;
            let eps = 0.003 / dir.norm();
            scene
                .trace_from(&from_origin, &dir, candidates.at(x, y), 1.0 - eps, None)
                .is_none()
        })
        .collect()
}

/// The pose `world_from_cam` as (translation, quaternion) for files.
pub fn pose_parts(p: &Pose) -> ([f64; 3], [f64; 4]) {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    ([t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
}

//! rdhslam's synthetic RDH world: sequences and calibration sets with exact ground truth.
//!
//! We have no recorded Kinect V2 + FLIR T1040 data, so every later stage is tested on renders
//! of this crate. The model and its assumptions:
//!
//! - **Renderer** ([`render`], [`scene`]): a CPU ray caster over analytic primitives (the room as
//!   the inside of a box, oriented boxes, spheres, capsules, ellipsoids, the hollow chessboard).
//!   Each camera renders in its own frame through its own lens: the ray of a pixel is
//!   `camera.normalized(pixel)` (Brown–Conrady undistortion of `rdh_core`), so projecting a
//!   rendered surface point with the true pose and calibration lands back on the pixel exactly.
//!   One sample per pixel, no shadows, no reflections, Lambertian shading with directional light
//!   (colour is view-independent). Parallel with rayon, deterministic.
//! - **Materials** ([`texture`]): procedural textures in surface coordinates (metres), hashed
//!   rectangles at three octaves, non-periodic and rich in corners; a temperature per surface.
//! - **Room** ([`layout`]) and **people** ([`people`]): furniture along the walls; 0–4
//!   articulated bodies walking, standing or sitting, with textured clothing.
//! - **Sensors** ([`sensor`]): Kinect V2-like depth (noise growing with range, 0.5–4.5 m, flying
//!   pixels at edges), colour blur and noise, thermal blur, noise and an 8-bit mapping, IR.
//! - **Motion** ([`motion`]): TUM-like smooth camera paths; streams with their own timestamps.
//! - **Output** ([`output`], [`calibration`]): the sequence folder of docs/formats.md plus ground truth,
//!   and calibration sets of the heated chessboard.
//!
//! The thermal mapping is the rig's: black-hot `grey = 255 (t_max − T) / (t_max − t_min)`. The
//! default synthetic range is 20–36 °C ([`world::DEFAULT_THERMAL_RANGE`]), not the paper's 20–45 °C:
//! with 20–45 °C the paper's person band [22, 95] means 35.7–42.8 °C, which excludes real skin
//! (≈ 34 °C) and clothing (30–32 °C); with 20–36 °C the band is 30.0–34.6 °C and people fall in it.
//! The range is written to `calibration.yaml`, so grey values convert back to temperatures.

pub mod calibration;
pub mod error;
pub mod layout;
pub mod motion;
pub mod output;
pub mod people;
pub mod render;
pub mod rng;
pub mod scene;
pub mod sensor;
pub mod texture;
pub mod world;

pub use calibration::{write_calibration_set, CalibrationConfig, CalibrationWorld};
pub use error::{Result, SynthError};
pub use output::{write_sequence, write_sequence_until, SequenceSummary};
pub use people::{read_people_jsonl, PeopleFrame, PersonGeometry};
pub use scene::BoardSpec;
pub use world::{FrameImages, FrameRender, Preset, RigChoice, SequenceConfig, Timing, World};

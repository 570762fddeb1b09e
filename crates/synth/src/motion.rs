//! Camera motion: smooth paths like the TUM RGB-D benchmark's, for a handheld camera.
//!
//! Every path is a smooth (infinitely differentiable) function of time, so the camera pose is
//! known exactly at every stream's own timestamp. A small handheld shake (±1.5 mm, ±0.15°, at
//! 1.7–4.3 Hz) is added on top. Camera frame: x right, y down, z forward (optical axis).
//!
//! - `Xyz`: translation along the camera's right/forward/up axes (sinusoids of incommensurate
//!   periods, amplitudes given), orientation almost constant (TUM `*_xyz`).
//! - `Halfsphere`: the camera moves on a half sphere (radius given) in front of its base
//!   position, always looking at a point 3 m ahead (TUM `*_halfsphere`).
//! - `Rpy`: rotations about the three axes at an almost fixed position (TUM `*_rpy`).
//! - `Loop`: a rounded rectangle through the room, the camera looking outwards at the walls at an
//!   angle to the direction of travel, with a walking bob; it comes back to where it started and
//!   walks on `overlap` metres into a second lap (0: it ends at its start), at rest at both
//!   ends. Speed and turn rate change continuously: the walk speeds up and slows down over
//!   1.5 s, and the heading is the path's tangent averaged over 2 m, so it turns into and out
//!   of each corner gradually.

use crate::rng::Rng;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rdh_core::Pose;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// The kind of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Translation along (right, forward, up), amplitudes in metres.
    Xyz {
        /// Amplitudes, metres.
        amplitude: [f64; 3],
    },
    /// On a half sphere of this radius.
    Halfsphere {
        /// Radius, metres.
        radius: f64,
    },
    /// Rotation amplitudes (yaw, pitch, roll), radians.
    Rpy {
        /// Amplitudes, radians.
        amplitude: [f64; 3],
    },
    /// A closed loop around the room.
    Loop {
        /// Centre (x, y).
        center: [f64; 2],
        /// Half extents (x, y) of the rounded rectangle.
        half: [f64; 2],
        /// Corner radius.
        corner: f64,
        /// Angle between the direction of travel and the view (positive = to the right).
        outward: f64,
        /// Metres walked past the start into a second lap (0: the walk ends at its start).
        overlap: f64,
    },
}

/// A camera path over a sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPath {
    /// The motion.
    pub motion: Motion,
    /// Base camera position.
    pub position: Point3<f64>,
    /// Base view direction, radians from +x.
    pub yaw: f64,
    /// Base pitch, radians (negative looks down).
    pub pitch: f64,
    /// Rate multiplier of the periodic motions.
    pub speed: f64,
    /// Sequence duration, seconds (the loop plus its overlap are walked in it).
    pub duration: f64,
    /// Phases of the shake.
    shake: [f64; 12],
}

/// The camera orientation (world_from_cam rotation) for a view direction and roll.
pub fn look(yaw: f64, pitch: f64, roll: f64) -> UnitQuaternion<f64> {
    let f = Vector3::new(
        pitch.cos() * yaw.cos(),
        pitch.cos() * yaw.sin(),
        pitch.sin(),
    );
    let right = f.cross(&Vector3::z()).normalize();
    let down = f.cross(&right);
    let (c, s) = (roll.cos(), roll.sin());
    let r2 = right * c + down * s;
    let d2 = down * c - right * s;
    let m = Matrix3::from_columns(&[r2, d2, f]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

impl CameraPath {
    /// A path; `seed` sets the shake's phases.
    pub fn new(
        motion: Motion,
        position: Point3<f64>,
        yaw: f64,
        pitch: f64,
        speed: f64,
        duration: f64,
        seed: u64,
    ) -> Self {
        let mut rng = Rng::new(seed, 0x200);
        let mut shake = [0.0; 12];
        for p in &mut shake {
            *p = rng.range(0.0, TAU);
        }
        CameraPath {
            motion,
            position,
            yaw,
            pitch,
            speed,
            duration,
            shake,
        }
    }

    /// Length of the loop's rounded rectangle (0 for other motions).
    pub fn loop_length(&self) -> f64 {
        match self.motion {
            Motion::Loop { half, corner, .. } => {
                4.0 * (half[0] - corner) + 4.0 * (half[1] - corner) + TAU * corner
            }
            _ => 0.0,
        }
    }

    /// Length of the whole walk: the loop and its overlap (0 for other motions).
    pub fn walk_length(&self) -> f64 {
        match self.motion {
            Motion::Loop { overlap, .. } => self.loop_length() + overlap.max(0.0),
            _ => 0.0,
        }
    }

    fn shake(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let f = [1.7, 2.9, 4.3];
        let mut pos = Vector3::zeros();
        let mut rot = Vector3::zeros();
        for axis in 0..3 {
            for (k, fk) in f.iter().enumerate() {
                let ph = self.shake[(axis * 3 + k) % 12] + 0.7 * k as f64;
                pos[axis] += 0.0015 / 3.0 * (TAU * fk * t + ph).sin();
                rot[axis] += (0.15f64).to_radians() / 3.0 * (TAU * fk * 1.13 * t + ph + 1.0).sin();
            }
        }
        (pos, rot)
    }

    /// The camera pose (world_from_cam) at time `t` seconds from the start.
    pub fn world_from_cam(&self, t: f64) -> Pose {
        let tau = t * self.speed;
        let w = |period: f64, phase: f64| (TAU * tau / period + phase).sin();
        let horizontal = |yaw: f64| {
            (
                Vector3::new(yaw.sin(), -yaw.cos(), 0.0),
                Vector3::new(yaw.cos(), yaw.sin(), 0.0),
            )
        };
        let (right, fwd) = horizontal(self.yaw);
        let up = Vector3::z();
        let (position, rotation) = match self.motion {
            Motion::Xyz { amplitude: a } => {
                let p = self.position
                    + right * (a[0] * w(9.0, 0.0))
                    + fwd * (a[1] * w(13.0, 1.0))
                    + up * (a[2] * w(7.0, 2.0));
                let q = look(
                    self.yaw + 0.04 * w(17.0, 0.5),
                    self.pitch + 0.03 * w(11.0, 1.5),
                    0.02 * w(15.0, 0.2),
                );
                (p, q)
            }
            Motion::Halfsphere { radius: r } => {
                let theta = 0.9 * w(16.0, 0.0);
                let phi = 0.5 * w(12.0, 0.5);
                let centre = self.position + fwd * r;
                let p = centre - fwd * (r * phi.cos() * theta.cos())
                    + right * (r * phi.cos() * theta.sin())
                    + up * (r * phi.sin());
                let target = self.position
                    + Vector3::new(
                        self.pitch.cos() * self.yaw.cos(),
                        self.pitch.cos() * self.yaw.sin(),
                        self.pitch.sin(),
                    ) * 3.0;
                let v = target - p;
                let q = look(v.y.atan2(v.x), (v.z / v.norm()).asin(), 0.05 * w(14.0, 0.3));
                (p, q)
            }
            Motion::Rpy { amplitude: a } => {
                let p = self.position + right * (0.02 * w(10.0, 0.0)) + up * (0.015 * w(8.0, 1.0));
                let q = look(
                    self.yaw + a[0] * w(14.0, 0.0),
                    self.pitch + a[1] * w(9.0, 1.0),
                    a[2] * w(11.0, 2.0),
                );
                (p, q)
            }
            Motion::Loop {
                center,
                half,
                corner,
                outward,
                ..
            } => {
                let length = self.loop_length();
                let (s, speed) = walk_progress(t, self.duration, self.walk_length());
                let (xy, _) = rounded_rect(center, half, corner, s.rem_euclid(length));
                let heading = blended_heading(half, corner, s, length);
                // Walking bob at 1.8 steps per second and a slow sway, both scaled by the speed
                // so that the camera is at rest, level and at its start pose at both ends.
                let gait = (speed / 0.6).min(1.0);
                let bob = 0.006 * gait * (TAU * 1.8 * t).sin();
                let p = Point3::new(xy[0], xy[1], self.position.z + bob);
                let roll = 0.015 * gait * (TAU * 0.9 * t).sin();
                let q = look(heading - outward, self.pitch, roll);
                (p, q)
            }
        };
        let (dp, dr) = self.shake(t);
        Isometry3::from_parts(
            Translation3::from(position.coords + dp),
            rotation * UnitQuaternion::from_scaled_axis(dr),
        )
    }
}

/// Time the loop walk takes to reach full speed from rest, and to stop again, seconds.
const WALK_RAMP: f64 = 1.5;

/// Arc length over which the loop's heading is averaged, metres. The tangent of the rounded
/// rectangle turns abruptly at each arc's ends (its curvature steps from 0 to 1/r), so a camera
/// following it would step from no turn to the full turn rate between two frames, which no
/// constant-velocity motion model (ORB-SLAM2's, ours) can predict. Averaging the tangent angle
/// over a window makes the turn rate ramp linearly in and out of each corner (continuous, with a
/// bounded angular acceleration). With a window longer than the arc (pi/2 r), the peak turn rate
/// is also lower than v/r: (pi r / 2) / (w r) rad per metre.
const TURN_BLEND: f64 = 2.0;

/// Arc length walked by time `t` and the speed then, for a walk of `length` metres in
/// `duration` seconds: from rest, a raised-cosine speed-up over `WALK_RAMP` seconds, a constant
/// speed, and a mirrored slow-down to rest at `duration`. Speed and acceleration are
/// continuous; the walk ends exactly at `length`.
fn walk_progress(t: f64, duration: f64, length: f64) -> (f64, f64) {
    if duration <= 0.0 {
        return (length, 0.0);
    }
    let x = (t / duration).clamp(0.0, 1.0);
    // Ramp share of the duration; at 0.5 the plateau vanishes (short sequences).
    let rho = (WALK_RAMP / duration).min(0.5);
    // Speed shape h(x) in [0, 1] and its integral H(x); H(1) = 1 - rho.
    let ramp = |x: f64| {
        let h = 0.5 * (1.0 - (PI * x / rho).cos());
        let big_h = 0.5 * x - rho / TAU * (PI * x / rho).sin();
        (big_h, h)
    };
    let (big_h, h) = if x < rho {
        ramp(x)
    } else if x > 1.0 - rho {
        let (big_h, h) = ramp(1.0 - x);
        (1.0 - rho - big_h, h)
    } else {
        (0.5 * rho + (x - rho), 1.0)
    };
    let top = length / (duration * (1.0 - rho));
    (length * big_h / (1.0 - rho), top * h)
}

/// The rounded rectangle's tangent angle averaged over `TURN_BLEND` metres of arc length around
/// `s` (unwrapped: 0 at the start, 2 pi after one lap, 2 pi more after each further lap). The
/// window stays on the first and last straight half-sides at the start and at each return to
/// it, so the blended heading is exactly 0 (mod 2 pi) there.
fn blended_heading(half: [f64; 2], r: f64, s: f64, length: f64) -> f64 {
    let (a, b) = (half[0] - r, half[1] - r);
    let w = TURN_BLEND.min(2.0 * a).min(length);
    if w <= 0.0 {
        return 0.0;
    }
    let arc = FRAC_PI_2 * r;
    // Integral of the unwrapped tangent angle from 0 to u within one lap (0 <= u <= length):
    // constant on the straights, slope 1/r on the arcs.
    let lap = |u: f64| {
        let pieces = [a, arc, 2.0 * b, arc, 2.0 * a, arc, 2.0 * b, arc, a];
        let mut acc = 0.0;
        let mut at = 0.0;
        let mut angle = 0.0;
        for (k, len) in pieces.iter().enumerate() {
            let slope = if k % 2 == 1 { 1.0 / r } else { 0.0 };
            let d = (u - at).clamp(0.0, *len);
            acc += angle * d + 0.5 * slope * d * d;
            if u <= at + len {
                return acc;
            }
            at += len;
            angle += slope * len;
        }
        acc
    };
    // Each lap adds 2 pi to the angle: the integral over n whole laps and a rest v is
    // n I(L) + 2 pi L n (n - 1) / 2 + 2 pi n v + I(v), for any integer n (before the start,
    // n = -1 gives the first straight continued backwards at angle 0).
    let full = lap(length);
    let integral = |u: f64| {
        let n = (u / length).floor();
        let v = (u - n * length).clamp(0.0, length);
        n * full + TAU * length * n * (n - 1.0) / 2.0 + TAU * n * v + lap(v)
    };
    (integral(s + 0.5 * w) - integral(s - 0.5 * w)) / w
}

/// Position and heading at arc length `s` of a rounded rectangle, counter-clockwise from the
/// middle of its bottom (south) side.
fn rounded_rect(c: [f64; 2], half: [f64; 2], r: f64, s: f64) -> ([f64; 2], f64) {
    let (a, b) = (half[0] - r, half[1] - r);
    // Segments: (length, kind); straight segments have start point and heading; arcs have a
    // centre and start angle.
    let corners = [
        ([c[0] + a, c[1] - b], -FRAC_PI_2),
        ([c[0] + a, c[1] + b], 0.0),
        ([c[0] - a, c[1] + b], FRAC_PI_2),
        ([c[0] - a, c[1] - b], PI),
    ];
    let straights = [
        ([c[0], c[1] - half[1]], 0.0, a),
        ([c[0] + half[0], c[1] - b], FRAC_PI_2, 2.0 * b),
        ([c[0] + a, c[1] + half[1]], PI, 2.0 * a),
        ([c[0] - half[0], c[1] + b], -FRAC_PI_2, 2.0 * b),
        ([c[0] - a, c[1] - half[1]], 0.0, a),
    ];
    let arc = FRAC_PI_2 * r;
    let mut s = s.max(0.0);
    for k in 0..5 {
        let (start, heading, len) = straights[k];
        if s <= len || k == 4 {
            let s = s.min(len);
            return (
                [start[0] + heading.cos() * s, start[1] + heading.sin() * s],
                heading,
            );
        }
        s -= len;
        let (centre, angle0) = corners[k];
        if s <= arc {
            let angle = angle0 + s / r;
            return (
                [centre[0] + r * angle.cos(), centre[1] + r * angle.sin()],
                angle + FRAC_PI_2,
            );
        }
        s -= arc;
    }
    (straights[0].0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loop preset's walk as tests/loop_closing.rs renders it.
    const LOOP_TEST_FRAMES: usize = 600;
    const LOOP_TEST_OVERLAP: f64 = crate::world::LOOP_OVERLAP;
    const LOOP_TEST_MAX_TURN: f64 = 1.2;

    fn max_rates(path: &CameraPath, duration: f64) -> (f64, f64) {
        let dt = 1.0 / 30.0;
        let (mut v, mut w) = (0.0f64, 0.0f64);
        let mut last = path.world_from_cam(0.0);
        for i in 1..(duration / dt) as usize {
            let cur = path.world_from_cam(i as f64 * dt);
            v = v.max((cur.translation.vector - last.translation.vector).norm() / dt);
            w = w.max(cur.rotation.angle_to(&last.rotation) / dt);
            last = cur;
        }
        (v, w)
    }

    #[test]
    fn look_builds_a_camera_frame() {
        let q = look(FRAC_PI_2, 0.0, 0.0);
        let f = q * Vector3::z();
        let down = q * Vector3::y();
        assert!((f - Vector3::y()).norm() < 1e-12);
        assert!((down + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn loop_closes_and_is_long() {
        let motion = Motion::Loop {
            center: [5.0, 4.0],
            half: [3.4, 2.4],
            corner: 1.0,
            outward: 0.9,
            overlap: 0.0,
        };
        let path = CameraPath::new(motion, Point3::new(0.0, 0.0, 1.4), 0.0, -0.2, 1.0, 40.0, 1);
        assert!(path.loop_length() >= 20.0, "{}", path.loop_length());
        let a = path.world_from_cam(0.0);
        let b = path.world_from_cam(40.0);
        assert!((a.translation.vector - b.translation.vector).norm() < 0.02);
        // The travelled path is the loop's length.
        let mut len = 0.0;
        let mut last = a;
        for i in 1..=4000 {
            let cur = path.world_from_cam(i as f64 * 0.01);
            len += (cur.translation.vector - last.translation.vector)
                .xy()
                .norm();
            last = cur;
        }
        assert!((len - path.loop_length()).abs() < 0.3, "{len}");
        let (v, w) = max_rates(&path, 40.0);
        assert!(v < 1.3 && w < 1.6, "speed {v} m/s, turn {w} rad/s");
    }

    /// A constant-velocity motion model predicts each frame from the last two; what it cannot
    /// predict is the change of velocity between frames. At the loop preset's fastest (600
    /// frames, 20 s, 30 fps) that change must stay small: the turn rate ramps into and out of
    /// the corners, the speed into and out of the walk.
    #[test]
    fn loop_speed_and_turn_rate_change_continuously() {
        let motion = Motion::Loop {
            center: [5.0, 4.0],
            half: [3.4, 2.4],
            corner: 1.0,
            outward: 0.95,
            overlap: LOOP_TEST_OVERLAP,
        };
        let (frames, dt) = (LOOP_TEST_FRAMES, 1.0 / 30.0);
        let duration = (frames - 1) as f64 * dt;
        let path = CameraPath::new(
            motion,
            Point3::new(0.0, 0.0, 1.4),
            0.0,
            -0.2,
            1.0,
            duration,
            1,
        );
        let poses: Vec<Pose> = (0..frames)
            .map(|i| path.world_from_cam(i as f64 * dt))
            .collect();
        // Velocities between consecutive frames (translation, rotation as a scaled axis).
        let vel: Vec<(Vector3<f64>, Vector3<f64>)> = poses
            .windows(2)
            .map(|p| {
                let d = p[0].inverse() * p[1];
                (
                    (p[1].translation.vector - p[0].translation.vector) / dt,
                    d.rotation.scaled_axis() / dt,
                )
            })
            .collect();
        let (mut dv, mut dw, mut w_max) = (0.0f64, 0.0f64, 0.0f64);
        for p in vel.windows(2) {
            dv = dv.max((p[1].0 - p[0].0).norm());
            dw = dw.max((p[1].1 - p[0].1).norm());
            w_max = w_max.max(p[1].1.norm());
        }
        eprintln!("loop at {frames} frames: turn rate up to {w_max:.3} rad/s, changing by {dw:.3} rad/s and speed by {dv:.3} m/s between frames");
        // Walking bob and handheld shake included; a tangent-following heading's turn rate
        // steps by v/r (1 to 2 rad/s here) at the ends of each corner.
        assert!(dw < 0.15, "turn rate changes by {dw} rad/s between frames");
        assert!(dv < 0.15, "speed changes by {dv} m/s between frames");
        assert!(w_max < LOOP_TEST_MAX_TURN, "turn rate {w_max} rad/s");
        // The walk passes its start (within a frame's step) when one lap is done.
        let pass = poses[frames / 2..]
            .iter()
            .map(|p| (p.translation.vector - poses[0].translation.vector).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(pass < 0.05, "passes {pass} m from the start");
    }

    #[test]
    fn loop_overlap_walks_past_the_start_into_a_second_lap() {
        let loop_motion = |overlap: f64| Motion::Loop {
            center: [5.0, 4.0],
            half: [3.4, 2.4],
            corner: 1.0,
            outward: 0.95,
            overlap,
        };
        let start = Point3::new(0.0, 0.0, 1.4);
        let path = CameraPath::new(loop_motion(5.0), start, 0.0, -0.2, 1.0, 30.0, 1);
        assert!((path.walk_length() - path.loop_length() - 5.0).abs() < 1e-12);
        let closed = CameraPath::new(loop_motion(0.0), start, 0.0, -0.2, 1.0, 30.0, 1);
        // Arc length and heading at the start of the second lap match the first lap's start:
        // the blended heading is periodic (2 pi per lap).
        let mut len = 0.0;
        let mut last = path.world_from_cam(0.0);
        let (mut at_lap, mut nearest) = (0.0, f64::INFINITY);
        for i in 1..=3000 {
            let t = i as f64 * 0.01;
            let cur = path.world_from_cam(t);
            len += (cur.translation.vector - last.translation.vector)
                .xy()
                .norm();
            let d = (cur.translation.vector - path.world_from_cam(0.0).translation.vector).norm();
            if t > 15.0 && d < nearest {
                (at_lap, nearest) = (len, d);
            }
            last = cur;
        }
        assert!((len - path.walk_length()).abs() < 0.3, "walked {len} m");
        assert!(
            (at_lap - path.loop_length()).abs() < 0.3,
            "back at {at_lap} m"
        );
        assert!(nearest < 0.02, "passes {nearest} m from the start");
        let (v, w) = max_rates(&path, 30.0);
        assert!(v < 1.6 && w < 1.6, "speed {v} m/s, turn {w} rad/s");
        // The end of the walk is the closed loop's first 5 m (same place, same heading).
        let end = path.world_from_cam(30.0);
        let s = 5.0;
        let (xy, _) = rounded_rect([5.0, 4.0], [3.4, 2.4], 1.0, s);
        assert!((end.translation.vector.xy() - nalgebra::Vector2::new(xy[0], xy[1])).norm() < 0.01);
        let h = blended_heading([3.4, 2.4], 1.0, s, closed.loop_length());
        let h2 = blended_heading(
            [3.4, 2.4],
            1.0,
            s + closed.loop_length(),
            closed.loop_length(),
        );
        assert!((h2 - h - TAU).abs() < 1e-9, "{h} {h2}");
    }

    #[test]
    fn handheld_motions_are_smooth_and_moderate() {
        for motion in [
            Motion::Xyz {
                amplitude: [0.35, 0.25, 0.15],
            },
            Motion::Halfsphere { radius: 0.45 },
            Motion::Rpy {
                amplitude: [0.45, 0.2, 0.25],
            },
        ] {
            let path = CameraPath::new(
                motion,
                Point3::new(4.0, 1.8, 1.4),
                FRAC_PI_2,
                -0.2,
                1.0,
                20.0,
                2,
            );
            let (v, w) = max_rates(&path, 20.0);
            assert!(v > 0.02 && v < 0.6, "{motion:?}: {v} m/s");
            assert!(w < 0.8, "{motion:?}: {w} rad/s");
        }
    }
}

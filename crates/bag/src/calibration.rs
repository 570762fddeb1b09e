//! A rig calibration skeleton from a bag's `sensor_msgs/CameraInfo` messages: each camera's
//! size, intrinsics and distortion. The extrinsics between the cameras are not in the
//! messages; the skeleton holds identity placeholders, marked as such, for `rdhslam
//! calibrate` to replace.
//!
//! Distortion: `plumb_bob` (k1, k2, p1, p2, k3) is the calibration file's own model.
//! `rational_polynomial` (k1..k6 with a radial quotient) is converted by a least-squares fit of
//! the radial polynomial over the image, tangential terms unchanged; the fit's worst error in
//! pixels is reported. A rectified stream (topic ending in `_rect`, as iai_kinect2's
//! `image_depth_rect`) is undistorted already: its camera is the projection matrix P with no
//! distortion.

use crate::decode::CAMERA_INFO_TYPE;
use crate::error::{BagError, Result};
use crate::frames::{list_topics, INDEX_PREFIX};
use crate::msg::{decode_camera_info, CameraInfo};
use crate::reader::{BagReader, TopicInfo};
use nalgebra::{Matrix3, Vector3};
use rdh_core::{Distortion, PinholeCamera};
use std::collections::HashMap;
use std::path::Path;

/// One camera of the skeleton and how it was derived.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFromInfo {
    /// The camera.
    pub camera: PinholeCamera,
    /// The topic it came from.
    pub topic: String,
    /// The distortion model of the message.
    pub model: String,
    /// Worst pixel error of a converted distortion model (0 when exact).
    pub fit_error_px: f64,
    /// True when the camera is the rectified projection (no distortion).
    pub rectified: bool,
}

/// The first CameraInfo message of each of `topics` (in the order given); a topic without
/// one is an error that lists the topics the bag has.
pub fn first_camera_infos(path: &Path, topics: &[&str]) -> Result<Vec<CameraInfo>> {
    let mut reader = BagReader::open_headers(path, INDEX_PREFIX)?;
    let mut found: Vec<Option<CameraInfo>> = vec![None; topics.len()];
    let mut counts: HashMap<usize, usize> = HashMap::new();
    let mut damage = None;
    while found.iter().any(Option::is_none) {
        let m = match reader.next_message() {
            Ok(Some(m)) => m,
            Ok(None) => break,
            Err(e @ BagError::Damaged { .. }) => {
                damage = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e),
        };
        *counts.entry(m.topic).or_insert(0) += 1;
        let topic = &reader.topics()[m.topic];
        for (i, t) in topics.iter().enumerate() {
            if found[i].is_some() || topic.name != *t {
                continue;
            }
            if topic.msg_type != CAMERA_INFO_TYPE {
                return Err(BagError::Topic {
                    path: path.to_path_buf(),
                    message: format!("topic {t} is {}, not {CAMERA_INFO_TYPE}", topic.msg_type),
                });
            }
            let info = decode_camera_info(&m.data, topic.serialization).map_err(|e| {
                BagError::Message {
                    path: path.to_path_buf(),
                    topic: t.to_string(),
                    index: counts[&m.topic] - 1,
                    message: e,
                }
            })?;
            found[i] = Some(info);
        }
    }
    let listed: Vec<(TopicInfo, usize)> = reader
        .topics()
        .iter()
        .enumerate()
        .map(|(i, t)| (t.clone(), counts.get(&i).copied().unwrap_or(0)))
        .collect();
    let mut out = Vec::new();
    for (i, f) in found.into_iter().enumerate() {
        match f {
            Some(info) => out.push(info),
            None => {
                return Err(BagError::Topic {
                    path: path.to_path_buf(),
                    message: format!(
                        "no {CAMERA_INFO_TYPE} message on {}{}, so no calibration can be written \
                         (name the topic with the --*-info-topic flags, or leave out \
                         --write-calibration); the bag has: {}",
                        topics[i],
                        if damage.is_some() {
                            " before the damage"
                        } else {
                            ""
                        },
                        list_topics(&listed)
                    ),
                })
            }
        }
    }
    Ok(out)
}

/// The calibration file's camera from a CameraInfo message of `topic`.
pub fn camera_from_info(
    info: &CameraInfo,
    topic: &str,
    image_topic: &str,
) -> std::result::Result<CameraFromInfo, String> {
    let (w, h) = (info.width as usize, info.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("{topic}: CameraInfo has size {w}x{h}"));
    }
    let rectified = image_topic.ends_with("_rect") || image_topic.contains("_rect/");
    if rectified {
        let p = &info.p;
        if p[0] <= 0.0 || p[5] <= 0.0 {
            return Err(format!(
                "{topic}: the projection matrix P has no focal length"
            ));
        }
        return Ok(CameraFromInfo {
            camera: PinholeCamera::new(w, h, [p[0], p[5], p[2], p[6]], Distortion::NONE),
            topic: topic.into(),
            model: info.distortion_model.clone(),
            fit_error_px: 0.0,
            rectified: true,
        });
    }
    let k = &info.k;
    if k[0] <= 0.0 || k[4] <= 0.0 {
        return Err(format!("{topic}: the intrinsics K have no focal length"));
    }
    let d = |i: usize| info.d.get(i).copied().unwrap_or(0.0);
    let (distortion, fit) = match info.distortion_model.as_str() {
        "plumb_bob" | "" => {
            if info.d.len() > 5 {
                return Err(format!(
                    "{topic}: plumb_bob with {} coefficients (expected 5)",
                    info.d.len()
                ));
            }
            (Distortion::from_array([d(0), d(1), d(2), d(3), d(4)]), 0.0)
        }
        "rational_polynomial" => {
            let (k1, k2, k3, err) = fit_rational(
                [d(0), d(1), d(4), d(5), d(6), d(7)],
                (w, h),
                [k[0], k[4], k[2], k[5]],
            );
            (Distortion::from_array([k1, k2, d(2), d(3), k3]), err)
        }
        other => {
            return Err(format!(
            "{topic}: distortion model `{other}` is not supported (plumb_bob, rational_polynomial)"
        ))
        }
    };
    Ok(CameraFromInfo {
        camera: PinholeCamera::new(w, h, [k[0], k[4], k[2], k[5]], distortion),
        topic: topic.into(),
        model: info.distortion_model.clone(),
        fit_error_px: fit,
        rectified: false,
    })
}

/// Fit `1 + k1 r² + k2 r⁴ + k3 r⁶` to the rational radial factor
/// `(1 + a1 r² + a2 r⁴ + a3 r⁶) / (1 + b1 r² + b2 r⁴ + b3 r⁶)` over the image's pixels;
/// returns (k1, k2, k3, worst error in pixels).
fn fit_rational(c: [f64; 6], size: (usize, usize), f: [f64; 4]) -> (f64, f64, f64, f64) {
    let [a1, a2, a3, b1, b2, b3] = c;
    let rational =
        |r2: f64| (1.0 + r2 * (a1 + r2 * (a2 + r2 * a3))) / (1.0 + r2 * (b1 + r2 * (b2 + r2 * b3)));
    let (fx, fy, cx, cy) = (f[0], f[1], f[2], f[3]);
    let mut samples = Vec::new();
    let steps = 40;
    for i in 0..=steps {
        for j in 0..=steps {
            let u = i as f64 / steps as f64 * (size.0 as f64 - 1.0);
            let v = j as f64 / steps as f64 * (size.1 as f64 - 1.0);
            let (x, y) = ((u - cx) / fx, (v - cy) / fy);
            samples.push((x, y, x * x + y * y));
        }
    }
    // Least squares on r (x, y) * (k1 r² + k2 r⁴ + k3 r⁶) = (x, y) * (rational - 1).
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for &(x, y, r2) in &samples {
        let row = Vector3::new(r2, r2 * r2, r2 * r2 * r2);
        let target = rational(r2) - 1.0;
        let weight = x * x * fx * fx + y * y * fy * fy;
        ata += row * row.transpose() * weight;
        atb += row * (target * weight);
    }
    let k = ata.lu().solve(&atb).unwrap_or_else(Vector3::zeros);
    let worst = samples
        .iter()
        .map(|&(x, y, r2)| {
            let fit = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]));
            let diff = rational(r2) - fit;
            ((x * diff * fx).powi(2) + (y * diff * fy).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    (k[0], k[1], k[2], worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn info(model: &str, d: Vec<f64>) -> CameraInfo {
        CameraInfo {
            header: Header {
                sec: 0,
                nanosec: 0,
                frame_id: String::new(),
            },
            height: 424,
            width: 512,
            distortion_model: model.into(),
            d,
            k: [365.0, 0.0, 256.0, 0.0, 365.0, 212.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                360.0, 0.0, 250.0, 0.0, 0.0, 361.0, 210.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        }
    }

    #[test]
    fn plumb_bob_is_taken_as_is_and_rectified_uses_p() {
        let i = info("plumb_bob", vec![0.1, -0.2, 0.001, 0.002, 0.05]);
        let c = camera_from_info(&i, "/c/camera_info", "/c/image").unwrap();
        assert_eq!(
            c.camera.distortion.to_array(),
            [0.1, -0.2, 0.001, 0.002, 0.05]
        );
        assert_eq!(c.camera.fx, 365.0);
        let r = camera_from_info(&i, "/c/camera_info", "/c/image_depth_rect").unwrap();
        assert!(r.rectified && r.camera.distortion.is_zero());
        assert_eq!((r.camera.fx, r.camera.cy), (360.0, 210.0));
        let e =
            camera_from_info(&info("equidistant", vec![0.0; 4]), "/c/ci", "/c/image").unwrap_err();
        assert!(e.contains("equidistant") && e.contains("/c/ci"), "{e}");
    }

    #[test]
    fn rational_polynomial_is_fitted() {
        // A rational model with zero denominator terms is a plumb_bob model: exact.
        let i = info(
            "rational_polynomial",
            vec![0.09, -0.27, 0.001, -0.002, 0.08, 0.0, 0.0, 0.0],
        );
        let c = camera_from_info(&i, "/c/ci", "/c/image").unwrap();
        let d = c.camera.distortion.to_array();
        assert!(
            (d[0] - 0.09).abs() < 1e-9 && (d[1] + 0.27).abs() < 1e-9 && (d[4] - 0.08).abs() < 1e-9,
            "{d:?}"
        );
        assert_eq!((d[2], d[3]), (0.001, -0.002));
        assert!(c.fit_error_px < 1e-6);
        // A real quotient is approximated to well under a pixel at this field of view.
        let i = info(
            "rational_polynomial",
            vec![0.3, -0.1, 0.0, 0.0, 0.0, 0.2, -0.05, 0.0],
        );
        let c = camera_from_info(&i, "/c/ci", "/c/image").unwrap();
        assert!(c.fit_error_px < 0.5, "{}", c.fit_error_px);
    }
}

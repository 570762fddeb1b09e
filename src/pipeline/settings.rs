//! The settings file: the algorithm's parameters (the rig is in `calibration.yaml`), OpenCV
//! FileStorage YAML with ORB-SLAM2's key names where they exist. Every key must be present and
//! every value is checked; an error names the file and the key. `config/settings.yaml` holds the
//! defaults with a comment on each key; [`RunSettings::to_yaml`] writes the same keys.

use crate::slam::{LoopClosingSettings, OrbSettings, Pinhole, SlamSettings, DEFAULT_TH_DEPTH};
use anyhow::{bail, Context, Result};
use rdh_core::fs_yaml::Reader;
use std::path::{Component, Path, PathBuf};

pub use rdh_mask::UnknownPolicy;

/// The settings-file spelling of an unknown-pixel policy.
pub fn unknown_policy_name(p: UnknownPolicy) -> &'static str {
    match p {
        UnknownPolicy::Static => "static",
        UnknownPolicy::Exclude => "exclude",
        UnknownPolicy::GeometricCheck => "geometric_check",
    }
}

/// The vocabulary shipped in `third_party/` (the default of `Vocabulary.file`).
pub fn default_vocabulary() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("third_party/rdhvoc_k10_l4.txt")
}

/// `a/b/../c` -> `a/c` without touching the file system (the file need not exist yet).
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

/// `target` as a path relative to the folder `base` when both are absolute (through `..` where
/// needed), else `target` itself.
fn relative_to(base: &Path, target: &Path) -> PathBuf {
    if !(base.is_absolute() && target.is_absolute()) {
        return target.to_owned();
    }
    let (base, target) = (normalise(base), normalise(target));
    let common = base
        .components()
        .zip(target.components())
        .take_while(|(a, b)| a == b)
        .count();
    let mut out = PathBuf::new();
    for _ in base.components().skip(common) {
        out.push("..");
    }
    for c in target.components().skip(common) {
        out.push(c);
    }
    out
}

/// Algorithm parameters that do not come from the rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    /// ORB-SLAM2 `Camera.bf` (virtual baseline x fx, pixels x metres); 0 = 0.08 m x fx.
    pub bf: f64,
    /// ORB-SLAM2 `ThDepth`: close-point threshold in virtual baselines.
    pub th_depth: f64,
    /// ORB-SLAM2 `Camera.fps`: a keyframe is due at least this often (frames).
    pub fps: i32,
    /// ORB extractor (`ORBextractor.*`).
    pub orb: OrbSettings,
    /// Depth accepted as a measurement (`Depth.min`, `Depth.max`), metres.
    pub min_depth: f64,
    /// See `min_depth`.
    pub max_depth: f64,
    /// `Depth.disparityWeight`: how much more a depth-backed keypoint's disparity is trusted
    /// than its pixel in pose and bundle adjustment; 0 = ORB-SLAM2's virtual right coordinate.
    pub disparity_weight: f64,
    /// `Tracking.minInitPoints`.
    pub min_init_points: i32,
    /// `Tracking.relocalisationFrames` ([`SlamSettings::relocalisation_frames`]).
    pub relocalisation_frames: i32,
    /// `Tracking.bruteForceRatio`.
    pub brute_force_ratio: f32,
    /// `Tracking.minDistanceRejection` (the paper's 2x-minimum-distance rejection).
    pub min_distance_rejection: bool,
    /// `LocalMapping.bundleAdjustment`.
    pub local_bundle_adjustment: bool,
    /// `LocalMapping.keyframeCulling`.
    pub keyframe_culling: bool,
    /// `LocalMapping.deterministicDelay`: in the repeatable mode, frames from a keyframe to its
    /// local mapping ([`SlamSettings::mapping_delay_frames`]).
    pub mapping_delay_frames: i32,
    /// `LocalMapping.windowKeyframes` ([`SlamSettings::ba_window_keyframes`]).
    pub ba_window_keyframes: i32,
    /// `LocalMapping.fixedKeyframes` ([`SlamSettings::ba_fixed_keyframes`]).
    pub ba_fixed_keyframes: i32,
    /// `LocalMapping.triangulation`: new points from keypoints matched in neighbouring
    /// keyframes (those without a close depth).
    pub triangulation: bool,
    /// `Mask.unknown`: how pixels outside the thermal view are used.
    pub unknown: UnknownPolicy,
    /// `Registration.depthHoleFill`: depth holes at most this many pixels wide take the
    /// colour seen at their background depth (0 = blank); see `RegisterOptions::hole_fill`.
    pub depth_hole_fill: usize,
    /// `Vocabulary.file`: the place-recognition vocabulary (DBoW2 text format); in the file a
    /// relative path is relative to the settings file's folder.
    pub vocabulary: PathBuf,
    /// `LoopClosing.enabled`: loop closing.
    pub loop_closing: bool,
    /// `LoopClosing.globalBundleAdjustment`: global BA after each loop.
    pub global_bundle_adjustment: bool,
}

impl Default for RunSettings {
    /// The core's defaults ([`SlamSettings::for_camera`], [`LoopClosingSettings`]), the
    /// geometric check for unknown pixels, blank depth holes and the shipped vocabulary.
    fn default() -> Self {
        let core = SlamSettings::for_camera(
            Pinhole {
                fx: 1.0,
                fy: 1.0,
                cx: 0.0,
                cy: 0.0,
            },
            1,
            1,
        );
        let loops = LoopClosingSettings::default();
        Self {
            bf: 0.0,
            th_depth: DEFAULT_TH_DEPTH,
            fps: core.max_frames_between_keyframes,
            orb: core.orb,
            min_depth: core.min_depth,
            max_depth: core.max_depth,
            disparity_weight: core.disparity_weight,
            min_init_points: core.min_init_points,
            relocalisation_frames: core.relocalisation_frames,
            brute_force_ratio: core.brute_force_ratio,
            min_distance_rejection: core.min_distance_rejection,
            local_bundle_adjustment: core.local_bundle_adjustment,
            keyframe_culling: core.keyframe_culling,
            mapping_delay_frames: core.mapping_delay_frames,
            ba_window_keyframes: core.ba_window_keyframes,
            ba_fixed_keyframes: core.ba_fixed_keyframes,
            triangulation: core.triangulation,
            unknown: UnknownPolicy::GeometricCheck,
            depth_hole_fill: 0,
            vocabulary: default_vocabulary(),
            loop_closing: loops.enabled,
            global_bundle_adjustment: loops.global_bundle_adjustment,
        }
    }
}

impl RunSettings {
    /// Read a settings file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read settings file {}", path.display()))?;
        Self::parse(&text, path)
    }

    /// Parse the text of a settings file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let r = Reader::open(text, path)?;
        let int = |key: &str| -> Result<i32> {
            let v = r.int(key)?;
            i32::try_from(v).map_err(|_| r.bad(key, "out of range").into())
        };
        let unknown = match r.text("Mask.unknown")?.as_str() {
            "static" => UnknownPolicy::Static,
            "exclude" => UnknownPolicy::Exclude,
            "geometric_check" => UnknownPolicy::GeometricCheck,
            other => {
                return Err(r
                    .bad(
                        "Mask.unknown",
                        format!("expected static, exclude or geometric_check, got {other:?}"),
                    )
                    .into())
            }
        };
        let s = Self {
            bf: r.real("Camera.bf")?,
            th_depth: r.real("ThDepth")?,
            fps: int("Camera.fps")?,
            orb: OrbSettings {
                n_features: int("ORBextractor.nFeatures")?,
                scale_factor: r.real("ORBextractor.scaleFactor")?,
                n_levels: int("ORBextractor.nLevels")?,
                ini_fast_threshold: int("ORBextractor.iniThFAST")?,
                min_fast_threshold: int("ORBextractor.minThFAST")?,
                cell_size: int("ORBextractor.cellSize")?,
            },
            min_depth: r.real("Depth.min")?,
            max_depth: r.real("Depth.max")?,
            disparity_weight: r.real("Depth.disparityWeight")?,
            min_init_points: int("Tracking.minInitPoints")?,
            relocalisation_frames: int("Tracking.relocalisationFrames")?,
            brute_force_ratio: r.real("Tracking.bruteForceRatio")? as f32,
            min_distance_rejection: r.flag("Tracking.minDistanceRejection")?,
            local_bundle_adjustment: r.flag("LocalMapping.bundleAdjustment")?,
            keyframe_culling: r.flag("LocalMapping.keyframeCulling")?,
            mapping_delay_frames: int("LocalMapping.deterministicDelay")?,
            ba_window_keyframes: int("LocalMapping.windowKeyframes")?,
            ba_fixed_keyframes: int("LocalMapping.fixedKeyframes")?,
            triangulation: r.flag("LocalMapping.triangulation")?,
            unknown,
            depth_hole_fill: {
                let v = r.int("Registration.depthHoleFill")?;
                usize::try_from(v)
                    .ok()
                    .filter(|v| *v <= 1000)
                    .ok_or_else(|| r.bad("Registration.depthHoleFill", "must be 0..=1000 pixels"))?
            },
            vocabulary: {
                let v = PathBuf::from(r.text("Vocabulary.file")?);
                if v.as_os_str().is_empty() {
                    return Err(r.bad("Vocabulary.file", "must name a file").into());
                }
                let base = path.parent().unwrap_or(Path::new(""));
                normalise(&if v.is_absolute() { v } else { base.join(v) })
            },
            loop_closing: r.flag("LoopClosing.enabled")?,
            global_bundle_adjustment: r.flag("LoopClosing.globalBundleAdjustment")?,
        };
        let bad =
            |key: &str, m: &str| -> Result<Self> { bail!("{}: key `{key}`: {m}", path.display()) };
        if s.bf < 0.0 {
            return bad("Camera.bf", "must be >= 0 (0 = 0.08 m x fx)");
        }
        if s.th_depth <= 0.0 {
            return bad("ThDepth", "must be > 0");
        }
        if !(0.0..=1000.0).contains(&s.disparity_weight) {
            return bad(
                "Depth.disparityWeight",
                "must be in 0..=1000 (0 = ORB-SLAM2's model)",
            );
        }
        if s.fps < 1 {
            return bad("Camera.fps", "must be >= 1");
        }
        if !(10..=100_000).contains(&s.min_init_points) {
            return bad("Tracking.minInitPoints", "must be 10..=100000 keypoints");
        }
        if !(0..=100_000).contains(&s.relocalisation_frames) {
            return bad(
                "Tracking.relocalisationFrames",
                "must be 0..=100000 frames (0 = never start a new map)",
            );
        }
        if !(0..=1000).contains(&s.mapping_delay_frames) {
            return bad("LocalMapping.deterministicDelay", "must be 0..=1000 frames");
        }
        if !(s.ba_window_keyframes == 0 || (2..=100_000).contains(&s.ba_window_keyframes)) {
            return bad(
                "LocalMapping.windowKeyframes",
                "must be 0 (no bound) or 2..=100000 keyframes",
            );
        }
        if !(0..=100_000).contains(&s.ba_fixed_keyframes) {
            return bad(
                "LocalMapping.fixedKeyframes",
                "must be 0..=100000 keyframes (0 = no bound)",
            );
        }
        if !(s.min_depth > 0.0 && s.max_depth > s.min_depth) {
            return bad("Depth.max", "need 0 < Depth.min < Depth.max");
        }
        Ok(s)
    }

    /// The settings file text (FileStorage YAML, the same keys `parse` reads).
    pub fn to_yaml(&self) -> String {
        let b = |v: bool| i32::from(v);
        format!(
            "%YAML:1.0\n---\n\
             # Virtual stereo baseline x fx (pixels x metres) of ORB-SLAM2's RGB-D model; 0 = 0.08 m x fx.\n\
             Camera.bf: {:.6}\n\
             # Points nearer than ThDepth baselines are close (new keyframe points, keyframe decision).\n\
             ThDepth: {:.6}\n\
             # A keyframe is made at least every Camera.fps frames while tracking needs one.\n\
             Camera.fps: {}\n\
             # ORB extractor: features per frame, pyramid scale and levels, FAST thresholds, cell edge (px).\n\
             ORBextractor.nFeatures: {}\n\
             ORBextractor.scaleFactor: {:.6}\n\
             ORBextractor.nLevels: {}\n\
             ORBextractor.iniThFAST: {}\n\
             ORBextractor.minThFAST: {}\n\
             ORBextractor.cellSize: {}\n\
             # Depth accepted as a measurement, metres.\n\
             Depth.min: {:.6}\n\
             Depth.max: {:.6}\n\
             # Weight of a depth-backed keypoint's disparity (bf / z) against its pixel in pose and\n\
             # bundle adjustment; 0 = ORB-SLAM2's virtual right coordinate, as noisy as a pixel (a\n\
             # depth noise of z^2 px / bf: 0.54 m at 4 m for fx 370); w > 0 models z^2 px / (w bf).\n\
             Depth.disparityWeight: {:.6}\n\
             # Depth-backed keypoints the first keyframe needs.\n\
             Tracking.minInitPoints: {}\n\
             # A lost tracker tries relocalisation for this many frames, then starts a new map (chained to\n\
             # the last pose by the motion model; it joins the old one when a frame relocalises there while it\n\
             # is young, else when loop closing finds a place both have seen); 0 = never.\n\
             Tracking.relocalisationFrames: {}\n\
             # Reference-keyframe matching: ratio test, and the paper's 2x-minimum-distance rejection (0/1).\n\
             Tracking.bruteForceRatio: {:.6}\n\
             Tracking.minDistanceRejection: {}\n\
             # Local mapping stages (0/1).\n\
             LocalMapping.bundleAdjustment: {}\n\
             LocalMapping.keyframeCulling: {}\n\
             # --deterministic: local mapping takes a keyframe this many frames after it was made and\n\
             # counts as busy until then (as a mapping thread does while it works); 0 = at once.\n\
             LocalMapping.deterministicDelay: {}\n\
             # Local bundle adjustment bounds: keyframes that move (the new one and its strongest\n\
             # covisible ones) and keyframes held fixed (those outside that see the most of its points);\n\
             # 0 = no bound (ORB-SLAM2: every covisible keyframe, every observer held fixed).\n\
             LocalMapping.windowKeyframes: {}\n\
             LocalMapping.fixedKeyframes: {}\n\
             # New points from keypoints without a close depth, matched in neighbouring keyframes (0/1).\n\
             LocalMapping.triangulation: {}\n\
             # Pixels the thermal camera does not see: static (use them), exclude (no features) or\n\
             # geometric_check (use their features; points made from them steer the pose only\n\
             # after several frames found them where a static point would be).\n\
             Mask.unknown: \"{}\"\n\
             # Depth holes at most this many pixels wide (beside depth edges) take the colour and\n\
             # thermal value seen at the background depth that bounds them; 0 leaves them blank.\n\
             # (Filling made more keyframes on synthetic edge-shadow holes: off by default.)\n\
             Registration.depthHoleFill: {}\n\
             # Place-recognition vocabulary for relocalisation (DBoW2 text format, e.g. ORB-SLAM2's ORBvoc.txt);\n\
             # a relative path is relative to this file's folder.\n\
             Vocabulary.file: \"{}\"\n\
             # Loop closing (0/1), and the global bundle adjustment after each loop (0/1).\n\
             LoopClosing.enabled: {}\n\
             LoopClosing.globalBundleAdjustment: {}\n",
            self.bf,
            self.th_depth,
            self.fps,
            self.orb.n_features,
            self.orb.scale_factor,
            self.orb.n_levels,
            self.orb.ini_fast_threshold,
            self.orb.min_fast_threshold,
            self.orb.cell_size,
            self.min_depth,
            self.max_depth,
            self.disparity_weight,
            self.min_init_points,
            self.relocalisation_frames,
            self.brute_force_ratio,
            b(self.min_distance_rejection),
            b(self.local_bundle_adjustment),
            b(self.keyframe_culling),
            self.mapping_delay_frames,
            self.ba_window_keyframes,
            self.ba_fixed_keyframes,
            b(self.triangulation),
            unknown_policy_name(self.unknown),
            self.depth_hole_fill,
            self.vocabulary.display(),
            b(self.loop_closing),
            b(self.global_bundle_adjustment),
        )
    }

    /// The settings file text for a file at `path`: as [`RunSettings::to_yaml`], with the
    /// vocabulary written relative to the file's folder (as the reader resolves it), so the
    /// file keeps working when the folder tree moves. `config/settings.yaml` is the defaults'.
    pub fn to_yaml_for(&self, path: &Path) -> String {
        let folder = std::path::absolute(path)
            .ok()
            .and_then(|p| p.parent().map(Path::to_owned))
            .unwrap_or_default();
        let mut relative = self.clone();
        relative.vocabulary = relative_to(&folder, &self.vocabulary);
        relative.to_yaml()
    }

    /// The core's settings for an undistorted camera of this size.
    pub fn slam_settings(
        &self,
        camera: Pinhole,
        width: usize,
        height: usize,
        deterministic: bool,
    ) -> SlamSettings {
        let mut s = SlamSettings::for_camera(camera, width, height);
        if self.bf > 0.0 {
            s.bf = self.bf;
        }
        s.close_depth = self.th_depth * s.bf / camera.fx;
        s.orb = self.orb;
        s.min_depth = self.min_depth;
        s.max_depth = self.max_depth;
        s.disparity_weight = self.disparity_weight;
        s.min_init_points = self.min_init_points;
        s.relocalisation_frames = self.relocalisation_frames;
        s.max_frames_between_keyframes = self.fps;
        s.brute_force_ratio = self.brute_force_ratio;
        s.min_distance_rejection = self.min_distance_rejection;
        s.local_bundle_adjustment = self.local_bundle_adjustment;
        s.keyframe_culling = self.keyframe_culling;
        s.mapping_delay_frames = self.mapping_delay_frames;
        s.ba_window_keyframes = self.ba_window_keyframes;
        s.ba_fixed_keyframes = self.ba_fixed_keyframes;
        s.triangulation = self.triangulation;
        s.geometric_check = self.unknown == UnknownPolicy::GeometricCheck;
        s.deterministic = deterministic;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_settings_read_back_equal() {
        let mut s = RunSettings::default();
        s.orb.n_features = 1200;
        s.unknown = UnknownPolicy::Exclude;
        s.min_distance_rejection = true;
        let back = RunSettings::parse(&s.to_yaml(), Path::new("s.yaml")).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn missing_and_bad_keys_are_named() {
        let text = RunSettings::default()
            .to_yaml()
            .replace("ThDepth: 40.000000\n", "");
        let e = RunSettings::parse(&text, Path::new("s.yaml")).unwrap_err();
        assert!(format!("{e:#}").contains("ThDepth"), "{e:#}");
        let text = RunSettings::default()
            .to_yaml()
            .replace("Camera.fps: 30", "Camera.fps: 0");
        let e = RunSettings::parse(&text, Path::new("s.yaml")).unwrap_err();
        assert!(format!("{e:#}").contains("Camera.fps"), "{e:#}");
        let text = RunSettings::default().to_yaml().replace(
            "LocalMapping.deterministicDelay: 2",
            "LocalMapping.deterministicDelay: -1",
        );
        let e = RunSettings::parse(&text, Path::new("s.yaml")).unwrap_err();
        assert!(
            format!("{e:#}").contains("s.yaml: key `LocalMapping.deterministicDelay`"),
            "{e:#}"
        );
        for (key, bad) in [
            ("LocalMapping.windowKeyframes", "1"),
            ("LocalMapping.windowKeyframes", "-3"),
            ("LocalMapping.fixedKeyframes", "-1"),
        ] {
            let text = RunSettings::default()
                .to_yaml()
                .replace(&format!("{key}: 20"), &format!("{key}: {bad}"));
            let e = RunSettings::parse(&text, Path::new("s.yaml")).unwrap_err();
            assert!(
                format!("{e:#}").contains(&format!("s.yaml: key `{key}`")),
                "{key}: {bad}: {e:#}"
            );
        }
        let text = RunSettings::default()
            .to_yaml()
            .replace("LocalMapping.fixedKeyframes: 20\n", "");
        let e = RunSettings::parse(&text, Path::new("s.yaml")).unwrap_err();
        assert!(
            format!("{e:#}").contains("LocalMapping.fixedKeyframes"),
            "{e:#}"
        );
    }

    #[test]
    fn vocabulary_path_is_relative_to_the_settings_file() {
        let text = RunSettings::default().to_yaml();
        let default = format!("Vocabulary.file: \"{}\"", default_vocabulary().display());
        assert!(text.contains(&default), "{text}");
        let rel = text.replace(&default, "Vocabulary.file: \"../voc/my.txt\"");
        let s = RunSettings::parse(&rel, Path::new("/data/config/s.yaml")).unwrap();
        assert_eq!(s.vocabulary, Path::new("/data/voc/my.txt"));
        let abs = text.replace(&default, "Vocabulary.file: \"/v/ORBvoc.txt\"");
        let s = RunSettings::parse(&abs, Path::new("/data/config/s.yaml")).unwrap();
        assert_eq!(s.vocabulary, Path::new("/v/ORBvoc.txt"));
        let e = RunSettings::parse(&text.replace(&default, ""), Path::new("s.yaml")).unwrap_err();
        assert!(format!("{e:#}").contains("Vocabulary.file"), "{e:#}");
    }

    #[test]
    fn shipped_settings_file_is_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/settings.yaml");
        assert_eq!(RunSettings::read(&path).unwrap(), RunSettings::default());
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text == RunSettings::default().to_yaml_for(&path),
            "config/settings.yaml is not the defaults' text: regenerate it with \
             `rdhslam settings defaults config/settings.yaml --force`"
        );
    }

    #[test]
    fn relative_paths_go_up_where_needed() {
        let r = |a: &str, b: &str| relative_to(Path::new(a), Path::new(b));
        assert_eq!(
            r("/a/config", "/a/third_party/v.txt"),
            Path::new("../third_party/v.txt")
        );
        assert_eq!(r("/a", "/a/v.txt"), Path::new("v.txt"));
        assert_eq!(r("/a/b/c", "/x/v.txt"), Path::new("../../../x/v.txt"));
        assert_eq!(r("rel", "/x/v.txt"), Path::new("/x/v.txt"));
    }
}

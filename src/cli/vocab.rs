//! `rdhslam vocab`: train a place-recognition vocabulary (DBoW2 text format) from images, or
//! describe one.

use super::progress::Progress;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use indicatif::ProgressBar;
use rdhslam::core::sequence::read_rgb;
use rdhslam::slam::{extract_orb, OrbSettings, TrainOptions, Vocabulary};
use std::path::{Path, PathBuf};

/// Arguments of `rdhslam vocab`.
#[derive(Debug, Args)]
pub struct VocabArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: VocabCommand,
}

/// The `vocab` subcommands.
#[derive(Debug, Subcommand)]
pub enum VocabCommand {
    /// Train a vocabulary: ORB features of every image (our extractor, grey conversion
    /// 0.299 R + 0.587 G + 0.114 B), then a k-majority tree of branching K and depth L with
    /// IDF weights; writes DBoW2's text format (the format of ORB-SLAM2's ORBvoc.txt).
    /// Training is deterministic: the same images and flags give the same file.
    Train(TrainArgs),
    /// Load a vocabulary (DBoW2 text format) and print its branching, depth, words and nodes.
    Info(InfoArgs),
}

/// Arguments of `rdhslam vocab train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Training images (PNG or JPEG, colour or grey), or folders whose .png/.jpg/.jpeg files
    /// are all used (sorted by name).
    #[arg(required = true, value_name = "IMAGES")]
    pub images: Vec<PathBuf>,
    /// Output vocabulary file (written atomically).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Branching factor k of the tree (2..=20).
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub branching: i32,
    /// Depth L of the tree (1..=10); the vocabulary has at most K^L words.
    #[arg(long, value_name = "L", default_value_t = 4)]
    pub depth: i32,
    /// ORB features per image (ORBextractor.nFeatures); the other extractor settings are the
    /// defaults of config/settings.yaml.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub features: i32,
    /// Use every N-th image only (after expanding folders), e.g. to thin a video sequence.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub every: usize,
    /// Seed of the k-means++ initialisation.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
}

/// Arguments of `rdhslam vocab info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The vocabulary file.
    pub file: PathBuf,
}

/// Run the subcommand.
pub fn run(args: &VocabArgs, quiet: bool) -> Result<()> {
    match &args.command {
        VocabCommand::Train(a) => train(a, quiet),
        VocabCommand::Info(a) => {
            let v = Vocabulary::load(&a.file)?;
            let i = v.info();
            println!(
                "{}: branching {}, depth {}, {} words, {} nodes",
                a.file.display(),
                i.branching,
                i.depth,
                i.words,
                i.nodes
            );
            Ok(())
        }
    }
}

/// Files named on the command line, folders expanded to their images (sorted).
fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("cannot list {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                        matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
                    })
                })
                .collect();
            files.sort();
            if files.is_empty() {
                bail!("{}: no .png/.jpg/.jpeg images in the folder", p.display());
            }
            out.extend(files);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            bail!("{}: no such image file or folder", p.display());
        }
    }
    Ok(out)
}

fn gray_of(path: &Path) -> Result<(Vec<u8>, usize, usize)> {
    let rgb = read_rgb(path)?;
    let (w, h) = rgb.size();
    let gray = rgb
        .data
        .chunks_exact(3)
        .map(|p| {
            let y = 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
            y.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    Ok((gray, w, h))
}

fn train(args: &TrainArgs, quiet: bool) -> Result<()> {
    if args.every == 0 {
        bail!("--every must be >= 1");
    }
    if args.features < 1 {
        bail!("--features must be >= 1");
    }
    let files: Vec<PathBuf> = expand(&args.images)?
        .into_iter()
        .step_by(args.every)
        .collect();
    let orb = OrbSettings {
        n_features: args.features,
        ..OrbSettings::default()
    };
    let start = std::time::Instant::now();
    let bar = Progress::new("ORB features", "images", files.len(), quiet);
    let mut images = Vec::with_capacity(files.len());
    for f in &files {
        let (gray, w, h) = gray_of(f)?;
        let features = extract_orb(&gray, w, h, None, &orb)
            .with_context(|| format!("ORB features of {}", f.display()))?;
        images.push(features.descriptors);
        bar.inc(1);
    }
    bar.finish();
    let n_descriptors: usize = images.iter().map(|d| d.len() / 32).sum();
    let spinner = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    spinner.set_message(format!(
        "clustering {n_descriptors} descriptors (k {}, L {})",
        args.branching, args.depth
    ));
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    let options = TrainOptions {
        branching: args.branching,
        depth: args.depth,
        seed: args.seed,
        ..TrainOptions::default()
    };
    let vocabulary = Vocabulary::train(&images, &options)?;
    spinner.finish_and_clear();
    vocabulary
        .save(&args.output)
        .with_context(|| format!("writing {}", args.output.display()))?;
    if !quiet {
        let i = vocabulary.info();
        println!(
            "{} images, {n_descriptors} descriptors -> {} words ({} nodes, k {}, L {}) in {:.1} s; wrote {}",
            files.len(),
            i.words,
            i.nodes,
            i.branching,
            i.depth,
            start.elapsed().as_secs_f64(),
            args.output.display()
        );
    }
    Ok(())
}

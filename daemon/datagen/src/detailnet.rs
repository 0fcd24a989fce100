//! detailNet's training pairs (paper §5 "Dataset"; format in
//! `models/detailnet/DATA.md`).
//!
//! Per fitted face M and per level: a random smooth λ field (caricNet's
//! recipe), X = exaggerate(λ), zoomed about the face centre; the level s is
//! the mean over X's triangles of sqrt(area in X / area in M) (projected, so
//! the zoom multiplies it). The pair (I_b, I_s) at level s is
//! `caric_stages::detail_enhance::training_pair`: I_b from the photo
//! downsampled by s, I_s from the full photo, both at I_d's scale. Random
//! P×P patches of each pair are streamed to disk as float16 NPY; whole pairs
//! of held-out faces are kept for the seam measure.
//!
//! Everything follows from `--seed` and the photos (in the order given).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

use caric_imaging::Plane;
use caric_stages::caric_recon::CaricRecon;
use caric_stages::detail_enhance::{TrainingPair, training_pair};
use caric_stages::sketch::{View, view_vertices};
use caric_stages::{ShapeRec, ShapeRecOptions};
use glam::Vec3;
use serde::Serialize;

use crate::caricnet::{NpyWriter, Rng, lambda_field, neighbours, random_bumps, region_centres, stream};
use crate::neutral_faces::fitted_photo;

#[derive(clap::Args)]
pub struct Args {
    /// Photos; every face found in each gives pairs.
    #[arg(required = true)]
    pub photos: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    /// Exaggerations (levels) per face.
    #[arg(long, default_value_t = 32)]
    pub levels: usize,
    /// Random patches per (I_b, I_s) pair.
    #[arg(long, default_value_t = 32)]
    pub patches: usize,
    /// Patch side, px.
    #[arg(long, default_value_t = 128)]
    pub patch: usize,
    /// Largest zoom of X about the face centre (log-uniform from 1).
    #[arg(long, default_value_t = 2.5)]
    pub max_zoom: f64,
    /// Share of the levels whose face is also stretched along one axis (x or
    /// y, at random), as a caricature stretches skin: by a factor
    /// log-uniform in [1.5, `--max-stretch`].
    #[arg(long, default_value_t = 0.5)]
    pub stretch_share: f64,
    #[arg(long, default_value_t = 3.0)]
    pub max_stretch: f64,
    /// Photos whose faces are held out (file names).
    #[arg(long, value_delimiter = ',', default_value = "biden.jpg,astronaut.png")]
    pub held_out: Vec<String>,
    /// Whole held-out pairs kept per held-out face, for the seam measure.
    #[arg(long, default_value_t = 8)]
    pub whole: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The smallest one-axis stretch of a stretched level.
const STRETCH_MIN: f64 = 1.5;

/// Purposes of the PRNG streams (caricNet's tags are 1–3).
const TAG_LEVEL: u64 = 11;
const TAG_PATCH: u64 = 12;

#[derive(Serialize)]
struct PatchLine<'a> {
    index: usize,
    source: &'a str,
    face: usize,
    level: usize,
    split: &'static str,
    /// The level s: the factor I_d is downsampled by (the larger of the two
    /// axes').
    scale: f32,
    /// The one-axis stretch on top of the zoom: `[x, y]`, one of them 1.
    stretch: [f32; 2],
    /// The exaggeration's own part of s (mean sqrt of area ratios before zoom).
    exaggeration: f32,
    zoom: f32,
    /// Top-left of the patch in the pair, px.
    at: [usize; 2],
    /// Mask pixels in the patch, fraction.
    coverage: f32,
}

#[derive(Serialize)]
struct WholeLine<'a> {
    source: &'a str,
    face: usize,
    level: usize,
    scale: [f32; 2],
    width: usize,
    height: usize,
    blurry: String,
    sharp: String,
    mask: String,
}

/// Mean over `tri2vtx` of sqrt(projected area at `to` / at `from`), over
/// triangles with a projected area in `from` (photo px²).
fn mean_scale(from: &[[f32; 3]], to: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> f64 {
    let area = |v: &[[f32; 3]], t: &[usize; 3]| {
        let [a, b, c] = t.map(|i| v[i]);
        0.5 * f64::from((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
    };
    let (sum, n) = tri2vtx
        .iter()
        .filter_map(|t| {
            let a0 = area(from, t);
            (a0 > 1e-3).then(|| (area(to, t) / a0).sqrt())
        })
        .fold((0.0, 0usize), |(s, n), r| (s + r, n + 1));
    if n == 0 { 1.0 } else { sum / n as f64 }
}

/// The `p × p` window of `plane` at `at`, channel-first.
fn window<const C: usize>(plane: &Plane<[f32; C]>, at: [usize; 2], p: usize) -> Vec<f32> {
    (0..C)
        .flat_map(|c| (0..p).flat_map(move |y| (0..p).map(move |x| plane.get(at[0] + x, at[1] + y)[c])))
        .collect()
}

fn grey(mask: &Plane<bool>) -> Plane<[f32; 1]> {
    mask.map(|&m| [f32::from(u8::from(m))])
}

/// Writes `plane` as a C×H×W float16 NPY.
fn write_whole<const C: usize>(path: &std::path::Path, plane: &Plane<[f32; C]>) -> Result<(), String> {
    let mut w = NpyWriter::create(path, &[C, plane.height, plane.width])?;
    for c in 0..C {
        w.push(&plane.data.iter().map(|q| q[c]).collect::<Vec<_>>())?;
    }
    w.finish()
}

/// `plane` in the top-left of a `w × h` plane (at least its size), `fill` elsewhere.
fn padded<T: Clone>(plane: &Plane<T>, w: usize, h: usize, fill: T) -> Plane<T> {
    let mut out = Plane::filled(w, h, fill);
    for y in 0..plane.height {
        let row = out.index(0, y);
        out.data[row..row + plane.width]
            .clone_from_slice(&plane.data[plane.index(0, y)..plane.index(0, y) + plane.width]);
    }
    out
}

pub fn run(args: &Args) -> Result<(), String> {
    let start = Instant::now();
    let p = args.patch;
    if args.levels == 0 || args.patches == 0 || p == 0 || args.max_zoom < 1.0 {
        return Err("--levels, --patches and --patch must be at least 1, --max-zoom at least 1".into());
    }
    if !(0.0..=1.0).contains(&args.stretch_share) || args.max_stretch.is_nan() || args.max_stretch < STRETCH_MIN {
        return Err(format!(
            "--stretch-share must be in [0, 1] and --max-stretch at least {STRETCH_MIN}"
        ));
    }
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let topology = sr.topology().clone();
    let refined = &topology.refined;
    let nv = refined.num_vertices();
    let nbrs = neighbours(&refined.tri2vtx, nv);
    let handles = [View::Front, View::Side].map(|v| view_vertices(refined, v));

    // Every face first, so the files' sizes are known up front.
    let mut faces = Vec::new();
    for path in &args.photos {
        let (name, photo, fits) = fitted_photo(&mut sr, path)?;
        eprintln!("{name}: {} face(s)", fits.len());
        let photo = std::rc::Rc::new(photo);
        faces.extend(
            fits.into_iter()
                .enumerate()
                .map(|(k, f)| (name.clone(), k, f, photo.clone())),
        );
    }
    if faces.is_empty() {
        return Err("no face found in any photo".into());
    }
    let n = faces.len() * args.levels * args.patches;
    std::fs::create_dir_all(args.out.join("heldout"))
        .map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let mut blurry = NpyWriter::create(&args.out.join("blurry.npy"), &[n, 3, p, p])?;
    let mut sharp = NpyWriter::create(&args.out.join("sharp.npy"), &[n, 3, p, p])?;
    let mut mask = NpyWriter::create(&args.out.join("mask.npy"), &[n, 1, p, p])?;
    let lines_path = args.out.join("samples.jsonl");
    let mut lines =
        BufWriter::new(File::create(&lines_path).map_err(|e| format!("cannot create {}: {e}", lines_path.display()))?);
    let whole_path = args.out.join("heldout").join("faces.jsonl");
    let mut whole =
        BufWriter::new(File::create(&whole_path).map_err(|e| format!("cannot create {}: {e}", whole_path.display()))?);
    let write_err = |e: std::io::Error| format!("cannot write to {}: {e}", args.out.display());

    let mut index = 0usize;
    let mut scales = Vec::new();
    for (fi, (source, face, fit, photo)) in faces.iter().enumerate() {
        let held = args.held_out.iter().any(|h| h == source);
        let split = if held { "test" } else { "train" };
        let mesh = &fit.mesh.vtx2xyz;
        let recon = CaricRecon::new(&topology, mesh, &fit.frame, &handles[0], &handles[1])
            .map_err(|e| format!("{source} face {face}: {e}"))?;
        let base: Vec<Vec3> = fit
            .landmarks
            .vtx2xyz
            .iter()
            .map(|&q| fit.frame.to_canonical(Vec3::from(q)))
            .collect();
        let centres = region_centres(&topology, &base);
        let points: Vec<Vec3> = mesh[..nv]
            .iter()
            .map(|&q| fit.frame.to_canonical(Vec3::from(q)))
            .collect();
        let m2xy: Vec<[f32; 2]> = mesh[..nv].iter().map(|q| [q[0], q[1]]).collect();
        let centre = fit.frame.translation;
        for level in 0..args.levels {
            let mut rng = Rng(stream(args.seed, TAG_LEVEL, (fi * args.levels + level) as u64));
            let bumps = random_bumps(&mut rng, &centres);
            let mut lambda: Vec<f64> = lambda_field(&points, &bumps, &nbrs)
                .iter()
                .map(|&l| f64::from(l))
                .collect();
            lambda.resize(recon.num_vertices(), 1.0);
            let zoom = rng.range(0.0, args.max_zoom.ln()).exp() as f32;
            let x: Vec<[f32; 3]> = recon
                .exaggerate(&lambda)
                .map_err(|e| format!("{source} face {face} level {level}: {e}"))?
                .iter()
                .map(|q| (centre + zoom * (Vec3::from(q.map(|c| c as f32)) - centre)).to_array())
                .collect();
            let exaggeration = (mean_scale(mesh, &x, &refined.tri2vtx) / f64::from(zoom)) as f32;
            // A one-axis stretch about the face centre on top.
            let mut stretch = [1.0f32; 2];
            if rng.range(0.0, 1.0) < args.stretch_share {
                let axis = usize::from(rng.range(0.0, 1.0) < 0.5);
                stretch[axis] = rng.range(STRETCH_MIN.ln(), args.max_stretch.ln()).exp() as f32;
            }
            let x: Vec<[f32; 3]> = x
                .iter()
                .map(|q| {
                    [
                        centre.x + stretch[0] * (q[0] - centre.x),
                        centre.y + stretch[1] * (q[1] - centre.y),
                        q[2],
                    ]
                })
                .collect();
            // Below 1 the photo would be upsampled: nothing to enhance.
            let s = stretch.map(|a| (f64::from(exaggeration) * f64::from(zoom) * f64::from(a)).max(1.0));
            scales.push(s[0].max(s[1]));
            let mut pair = training_pair(photo, &m2xy, &x, &refined.tri2vtx, s);
            // Patches need a P×P canvas: pad small pairs with black, unmasked.
            if pair.mask.width < p || pair.mask.height < p {
                let (w, h) = (pair.mask.width.max(p), pair.mask.height.max(p));
                pair = TrainingPair {
                    blurry: padded(&pair.blurry, w, h, [0.0; 3]),
                    sharp: padded(&pair.sharp, w, h, [0.0; 3]),
                    mask: padded(&pair.mask, w, h, false),
                };
            }
            let (w, h) = (pair.mask.width, pair.mask.height);
            let inside: Vec<usize> = (0..w * h).filter(|&i| pair.mask.data[i]).collect();
            if inside.is_empty() {
                return Err(format!(
                    "{source} face {face} level {level}: the render covers no pixel"
                ));
            }
            let m1 = grey(&pair.mask);
            for _ in 0..args.patches {
                let mut prng = Rng(stream(args.seed, TAG_PATCH, index as u64));
                // Centred on a random face pixel, moved inside the canvas.
                let c = inside[prng.below(inside.len())];
                let at = [
                    (c % w).saturating_sub(p / 2).min(w - p),
                    (c / w).saturating_sub(p / 2).min(h - p),
                ];
                let mw = window(&m1, at, p);
                blurry.push(&window(&pair.blurry, at, p))?;
                sharp.push(&window(&pair.sharp, at, p))?;
                mask.push(&mw)?;
                let line = PatchLine {
                    index,
                    source,
                    face: *face,
                    level,
                    split,
                    scale: s[0].max(s[1]) as f32,
                    stretch,
                    exaggeration,
                    zoom,
                    at,
                    coverage: mw.iter().sum::<f32>() / (p * p) as f32,
                };
                writeln!(lines, "{}", serde_json::to_string(&line).map_err(|e| e.to_string())?).map_err(write_err)?;
                index += 1;
            }
            if held && level < args.whole {
                let stem = format!("{}_{face}_{level}", source.replace('.', "_"));
                let names = ["blurry", "sharp", "mask"].map(|k| format!("{stem}_{k}.npy"));
                let dir = args.out.join("heldout");
                write_whole(&dir.join(&names[0]), &pair.blurry)?;
                write_whole(&dir.join(&names[1]), &pair.sharp)?;
                write_whole(&dir.join(&names[2]), &m1)?;
                let [b, s_, m] = names;
                let rec = WholeLine {
                    source,
                    face: *face,
                    level,
                    scale: s.map(|v| v as f32),
                    width: w,
                    height: h,
                    blurry: b,
                    sharp: s_,
                    mask: m,
                };
                writeln!(whole, "{}", serde_json::to_string(&rec).map_err(|e| e.to_string())?).map_err(write_err)?;
            }
        }
        eprintln!(
            "{source} face {face} ({split}): {} levels, {index} patches so far, {:.0} s",
            args.levels,
            start.elapsed().as_secs_f64()
        );
    }
    blurry.finish()?;
    sharp.finish()?;
    mask.finish()?;
    lines.flush().map_err(write_err)?;
    whole.flush().map_err(write_err)?;
    scales.sort_by(f64::total_cmp);
    let q = |f: f64| scales[((scales.len() - 1) as f64 * f) as usize];
    eprintln!(
        "wrote {index} patches of {p}² from {} faces to {} in {:.1} s; level s: min {:.2}, median {:.2}, max {:.2}",
        faces.len(),
        args.out.display(),
        start.elapsed().as_secs_f64(),
        q(0.0),
        q(0.5),
        q(1.0)
    );
    Ok(())
}

//! Held-out evaluation of caricInfer on a `caric-datagen caricnet` set, in
//! the units that matter to a user: the vertex error of the reconstructed
//! caricature against the true exaggerated mesh, in canonical mm, and the
//! MSE of the λ map.
//!
//! For every held-out sample (source photo in `--held-out`, as
//! `models/caricnet/train.py` splits): M0 from `variants.json`, the true M_c
//! = exaggerate(λ_true) with the sample's expression put back, its projected
//! curves as the sketch, and then each method reconstructs M_c from the
//! sketch through the product's own loop — λ, exaggeration with the sample's
//! expression (known, not read: λ is what is measured), handle deformation
//! to the sketch in the sample's view:
//! * `naive`: λ = 1 (naiveDeform, handle deformation alone);
//! * `caricnet`: λ from the model on the sample's stored maps.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use caric_stages::caric_infer::{CaricNet, FaceEncoding, FaceMaps, Flattener, LAMBDA_RANGE, MAP_SIZE};
use caric_stages::caric_recon::{CaricRecon, VertexTarget};
use caric_stages::expression::{FaceExpression, RigShape, RigWeights};
use caric_stages::shape_rec::FaceFrame;
use caric_stages::sketch::{SideView, View, view_curves, view_vertices};
use caric_stages::{FaceTopology, ShapeRec, ShapeRecOptions};
use glam::{Mat3, Vec3};
use serde::Deserialize;

use crate::caricnet::expressed_caricature;

#[derive(clap::Args)]
pub struct Args {
    /// One view's folder of a `caric-datagen caricnet` set (…/front or …/side).
    #[arg(long)]
    data: PathBuf,
    /// The caricNet model to evaluate beside naiveDeform.
    #[arg(long)]
    model: Option<PathBuf>,
    /// How the model takes the face: `laplacian` (caricNet's L_d, L_m) or
    /// `position` (the caricNet-Vertex ablation's pos.npy).
    #[arg(long, value_enum, default_value_t = FaceInput::Laplacian)]
    face: FaceInput,
    /// Source photos held out of training.
    #[arg(long, value_delimiter = ',', default_value = "biden.jpg,astronaut.png")]
    held_out: Vec<String>,
    /// Evaluate every n-th held-out sample only.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Write the figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum FaceInput {
    Laplacian,
    Position,
}

#[derive(Deserialize)]
struct VariantsFile {
    variants: Vec<VariantRecord>,
}

#[derive(Deserialize)]
struct VariantRecord {
    id: usize,
    photo_size: [u32; 2],
    frame: FrameRecord,
    base_vertices: Vec<[f32; 3]>,
}

#[derive(Deserialize)]
struct FrameRecord {
    rotation_columns: [[f32; 3]; 3],
    scale: f32,
    translation: [f32; 3],
}

#[derive(Deserialize)]
struct SampleRecord {
    index: usize,
    source: String,
    variant: usize,
    /// The sketch's expression, rig weights by MediaPipe name.
    #[serde(default)]
    expression: BTreeMap<String, f32>,
}

/// Rows of a float16 NPY file, read one at a time.
struct Npy {
    file: File,
    offset: u64,
    row: usize,
    rows: usize,
}

impl Npy {
    fn open(path: &Path) -> Result<Self, String> {
        let mut file = File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        let mut pre = [0u8; 10];
        file.read_exact(&mut pre)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if &pre[..6] != b"\x93NUMPY" || pre[6] != 1 {
            return Err(format!("{}: not an NPY v1 file", path.display()));
        }
        let len = u16::from_le_bytes([pre[8], pre[9]]) as usize;
        let mut header = vec![0u8; len];
        file.read_exact(&mut header)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let header = String::from_utf8_lossy(&header).into_owned();
        if !header.contains("'descr': '<f2'") {
            return Err(format!("{}: expected float16 data, header {header}", path.display()));
        }
        let dims: Vec<usize> = header
            .split("'shape': (")
            .nth(1)
            .and_then(|s| s.split(')').next())
            .map(|s| s.split(',').filter_map(|d| d.trim().parse().ok()).collect())
            .ok_or_else(|| format!("{}: no shape in header", path.display()))?;
        let rows = *dims.first().ok_or_else(|| format!("{}: empty shape", path.display()))?;
        Ok(Self {
            file,
            offset: 10 + len as u64,
            row: dims[1..].iter().product(),
            rows,
        })
    }

    fn read(&mut self, i: usize) -> Result<Vec<f32>, String> {
        if i >= self.rows {
            return Err(format!("row {i} of {}", self.rows));
        }
        let mut bytes = vec![0u8; self.row * 2];
        self.file
            .seek(SeekFrom::Start(self.offset + (i * self.row * 2) as u64))
            .map_err(|e| e.to_string())?;
        self.file.read_exact(&mut bytes).map_err(|e| e.to_string())?;
        Ok(bytes
            .chunks_exact(2)
            .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
            .collect())
    }
}

/// A variant's caricRecon, rig, M0 (`#V×3` photo px) and frame.
type VariantSetup = (CaricRecon, FaceExpression, Vec<[f64; 3]>, FaceFrame);

/// Pixel-major `#64²×C` from channel-major rows.
fn pixels<const C: usize>(row: &[f32]) -> Vec<[f32; C]> {
    let n = MAP_SIZE * MAP_SIZE;
    (0..n).map(|p| std::array::from_fn(|c| row[c * n + p])).collect()
}

#[derive(Default)]
struct Tally {
    vertex_mm: f64,
    lambda_mse: f64,
    /// λ-map MSE with another person's L_d, L_m swapped in (personalization).
    swapped_mse: f64,
    samples: usize,
}

impl Tally {
    fn mean(&self) -> (f64, f64) {
        let n = self.samples.max(1) as f64;
        (self.vertex_mm / n, self.lambda_mse / n)
    }
}

pub fn run(args: &Args) -> Result<(), String> {
    let json = evaluate(args)?;
    if let Some(path) = &args.json {
        std::fs::write(
            path,
            serde_json::to_string_pretty(&json).map_err(|e| e.to_string())? + "\n",
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The figures of the evaluation (as `--json` writes them), printed as a
/// table on the way.
fn evaluate(args: &Args) -> Result<serde_json::Value, String> {
    let view = match args.data.file_name().and_then(|n| n.to_str()) {
        Some("front") => View::Front,
        Some("side") => View::Side,
        _ => {
            return Err(format!(
                "{}: expected a folder named front or side",
                args.data.display()
            ));
        }
    };
    let read = |name: &str| std::fs::read_to_string(args.data.join(name)).map_err(|e| format!("{name}: {e}"));
    let variants: VariantsFile =
        serde_json::from_str(&read("variants.json")?).map_err(|e| format!("variants.json: {e}"))?;
    let samples: Vec<SampleRecord> = read("samples.jsonl")?
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).map_err(|e| format!("samples.jsonl: {e}")))
        .collect::<Result<_, _>>()?;
    let held: Vec<&SampleRecord> = samples
        .iter()
        .filter(|s| args.held_out.contains(&s.source))
        .step_by(args.every.max(1))
        .collect();
    if held.is_empty() {
        return Err("no held-out sample in the set".into());
    }
    let encoding = match args.face {
        FaceInput::Laplacian => FaceEncoding::Laplacian,
        FaceInput::Position => FaceEncoding::Position,
    };
    let mut net = args
        .model
        .as_deref()
        .map(|m| CaricNet::load_encoding(m, encoding))
        .transpose()
        .map_err(|e| e.to_string())?;
    let sr = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let topo: &FaceTopology = sr.topology();
    let flat = Flattener::new(topo);
    let n = topo.refined.num_vertices();
    let open = |k: &str| Npy::open(&args.data.join(format!("{k}.npy")));
    let (mut sd, mut sm, mut lam_map, mut lam_vtx) =
        (open("sd")?, open("sm")?, open("lambda")?, open("lambda_vertex")?);
    // The face's maps of a sample, as the model takes them.
    let mut face = match encoding {
        FaceEncoding::Laplacian => FaceFiles::Laplacian(open("ld")?, open("lm")?),
        FaceEncoding::Position => FaceFiles::Position(open("pos")?),
    };
    // Over every held-out sample, and over the neutral ones alone (the
    // sketches a session feeds caricNet, the expression's read taken off).
    let (mut naive, mut caricnet) = (Tally::default(), Tally::default());
    let (mut naive_neutral, mut caricnet_neutral) = (Tally::default(), Tally::default());
    let handles = |v| view_vertices(&topo.refined, v);
    let mut current: Option<(usize, VariantSetup)> = None;
    for s in &held {
        if current.as_ref().is_none_or(|c| c.0 != s.variant) {
            let v = variants
                .variants
                .iter()
                .find(|v| v.id == s.variant)
                .ok_or_else(|| format!("no variant {}", s.variant))?;
            let c = v.frame.rotation_columns;
            let frame = FaceFrame {
                rotation: Mat3::from_cols(Vec3::from(c[0]), Vec3::from(c[1]), Vec3::from(c[2])),
                scale: v.frame.scale,
                translation: Vec3::from(v.frame.translation),
            };
            let m0 = sr.subdivide(&v.base_vertices, &frame, v.photo_size[0], v.photo_size[1]);
            let recon = CaricRecon::new(topo, &m0.vtx2xyz, &frame, &handles(View::Front), &handles(View::Side))
                .map_err(|e| e.to_string())?;
            let expression = FaceExpression::on_neutral(topo, &v.base_vertices, frame).map_err(|e| e.to_string())?;
            let x0 = m0.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
            current = Some((s.variant, (recon, expression, x0, frame)));
        }
        let (recon, expression, x0, frame) = &current.as_ref().expect("set above").1;
        let weights: RigWeights = s
            .expression
            .iter()
            .map(|(name, &w)| {
                RigShape::from_name(name)
                    .map(|shape| (shape, w))
                    .ok_or_else(|| format!("sample {}: no rig shape {name}", s.index))
            })
            .collect::<Result<_, _>>()?;
        // The expression is the sample's own (an oracle read): what is
        // measured is λ.
        let expressed = |lambda: &[f64]| expressed_caricature(topo, recon, expression, x0, lambda, &weights);
        let mut lambda_true = vec![1.0f64; recon.num_vertices()];
        for (l, v) in lambda_true.iter_mut().zip(lam_vtx.read(s.index)?) {
            *l = f64::from(v);
        }
        let truth = expressed(&lambda_true)?;
        // The sketch: the true M_c's curves in this view.
        let side = SideView { frame: *frame };
        let targets: Vec<VertexTarget> = view_curves(&topo.refined, view)
            .iter()
            .flat_map(|(_, c)| c.vertices.clone())
            .map(|v| {
                let p = truth[v];
                let at = match view {
                    View::Front => [p[0], p[1]],
                    View::Side => side
                        .project(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
                        .as_dvec2()
                        .to_array(),
                };
                VertexTarget { vtx: v, target: at }
            })
            .collect();
        let error_mm = |m: &[[f64; 3]]| -> f64 {
            (0..n)
                .map(|v| (0..3).map(|k| (m[v][k] - truth[v][k]).powi(2)).sum::<f64>().sqrt())
                .sum::<f64>()
                / n as f64
                / f64::from(frame.scale)
        };
        let true_map = lam_map.read(s.index)?;
        let map_mse = |pred: &dyn Fn(usize) -> f64| -> f64 {
            let (mut sum, mut count) = (0.0, 0.0);
            for (p, &t) in true_map.iter().enumerate() {
                if t > 0.0 {
                    sum += (pred(p) - f64::from(t)).powi(2);
                    count += 1.0;
                }
            }
            sum / count
        };
        let m = recon
            .deform(&expressed(&vec![1.0; recon.num_vertices()])?, view, &targets)
            .map_err(|e| e.to_string())?;
        let neutral = weights.is_empty();
        for t in std::iter::once(&mut naive).chain(neutral.then_some(&mut naive_neutral)) {
            t.vertex_mm += error_mm(&m);
            t.lambda_mse += map_mse(&|_| 1.0);
            t.samples += 1;
        }
        if let Some(net) = net.as_mut() {
            let (a, b) = (pixels::<2>(&sd.read(s.index)?), pixels::<1>(&sm.read(s.index)?));
            let own = face.read(s.index)?;
            let pred = net.predict(&a, &b, own.maps(), view).map_err(|e| e.to_string())?;
            // The same sketch on another person's face: the first held-out
            // sample from another source photo.
            let other = held
                .iter()
                .find(|o| o.source != s.source)
                .ok_or("one source photo only: no swap")?;
            let theirs = face.read(other.index)?;
            let swapped = net.predict(&a, &b, theirs.maps(), view).map_err(|e| e.to_string())?;
            let swapped_mse = map_mse(&|p| f64::from(swapped[p][0]));
            let mut lambda = vec![1.0f64; recon.num_vertices()];
            for (l, v) in lambda.iter_mut().zip(flat.sample(&pred)) {
                *l = f64::from(v).clamp(LAMBDA_RANGE.0, LAMBDA_RANGE.1);
            }
            let me = expressed(&lambda)?;
            let m = recon.deform(&me, view, &targets).map_err(|e| e.to_string())?;
            for t in std::iter::once(&mut caricnet).chain(neutral.then_some(&mut caricnet_neutral)) {
                t.swapped_mse += swapped_mse;
                t.vertex_mm += error_mm(&m);
                t.lambda_mse += map_mse(&|p| f64::from(pred[p][0]));
                t.samples += 1;
            }
        }
    }
    println!(
        "{} held-out samples ({:?} view, sources {:?}), {} of them neutral",
        naive.samples, view, args.held_out, naive_neutral.samples
    );
    println!("| method | vertex error, mm | λ-map MSE | neutral samples: vertex error, mm | λ-map MSE |");
    println!("|---|---|---|---|---|");
    let row = |all: &Tally, neutral: &Tally| {
        let ((v, m), (nv, nm)) = (all.mean(), neutral.mean());
        (
            format!("{v:.3} | {m:.5} | {nv:.3} | {nm:.5}"),
            serde_json::json!({"vertex_mm": v, "lambda_mse": m,
            "neutral": {"samples": neutral.samples, "vertex_mm": nv, "lambda_mse": nm}}),
        )
    };
    let (text, naive_json) = row(&naive, &naive_neutral);
    println!("| naiveDeform (λ = 1 + handles) | {text} |");
    let mut json = serde_json::json!({"view": view.name(), "held_out": args.held_out, "samples": naive.samples,
        "naive": naive_json});
    if net.is_some() {
        let (text, mut caricnet_json) = row(&caricnet, &caricnet_neutral);
        let swapped = caricnet.swapped_mse / caricnet.samples.max(1) as f64;
        println!("| caricNet (+ handles) | {text} |");
        println!("| caricNet with another person's face maps | — | {swapped:.5} | | |");
        caricnet_json["lambda_mse_other_face"] = swapped.into();
        json["caricnet"] = caricnet_json;
    }
    Ok(json)
}

/// The face-map files of a set, in a model's encoding.
enum FaceFiles {
    Laplacian(Npy, Npy),
    Position(Npy),
}

/// One sample's face maps, pixel-major.
enum FaceSample {
    Laplacian(Vec<[f32; 3]>, Vec<[f32; 1]>),
    Position(Vec<[f32; 3]>),
}

impl FaceFiles {
    fn read(&mut self, index: usize) -> Result<FaceSample, String> {
        Ok(match self {
            FaceFiles::Laplacian(ld, lm) => {
                FaceSample::Laplacian(pixels::<3>(&ld.read(index)?), pixels::<1>(&lm.read(index)?))
            }
            FaceFiles::Position(pos) => FaceSample::Position(pixels::<3>(&pos.read(index)?)),
        })
    }
}

impl FaceSample {
    fn maps(&self) -> FaceMaps<'_> {
        match self {
            FaceSample::Laplacian(ld, lm) => FaceMaps::Laplacian { ld, lm },
            FaceSample::Position(pos) => FaceMaps::Position(pos),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caricnet::{self, Views};

    /// On faces caricNet never saw (the held-out people), sketched with
    /// expressions, the product's loop with caricNet's λ reconstructs the
    /// caricature closer than λ = 1 (naiveDeform) does, in both views.
    #[test]
    fn caricnet_beats_naive_deform_on_held_out_expressed_sketches() {
        let fixtures = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures"));
        let dir = std::env::temp_dir().join(format!("caric-datagen-evaluate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        caricnet::generate(&caricnet::Args {
            photos: vec![fixtures.join("biden.jpg"), fixtures.join("astronaut.png")],
            out: dir.clone(),
            samples: 64,
            seed: 3,
            view: Views::Both,
            variants: 1,
            expressions: 1.0,
        })
        .unwrap();
        let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/caricnet/caricnet.onnx");
        for view in ["front", "side"] {
            let figures = evaluate(&Args {
                data: dir.join(view),
                model: Some(model.clone()),
                face: FaceInput::Laplacian,
                held_out: vec!["biden.jpg".into(), "astronaut.png".into()],
                every: 1,
                json: None,
            })
            .unwrap();
            let mm = |method: &str| figures[method]["vertex_mm"].as_f64().unwrap();
            eprintln!(
                "{view}: caricNet {:.3} mm, naiveDeform {:.3} mm",
                mm("caricnet"),
                mm("naive")
            );
            assert!(mm("caricnet") < 0.9 * mm("naive"), "{view}: {figures}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

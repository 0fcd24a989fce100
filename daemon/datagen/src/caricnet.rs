//! caricNet's synthetic training set (paper §4.2 "Dataset and Training";
//! format in `models/caricnet/DATA.md`).
//!
//! Base faces are the fits of real photos with their expression taken off
//! (neutral, §4.3's M⁰), their mirror images, and smooth random identity
//! changes of both ("variants"). Each sample takes a variant M0 and a random
//! smooth λ field (a Gaussian bump of random factor at the centre of each
//! semantic region, then smoothed), solves M_c = exaggerate(λ), puts a random
//! expression back on most (the paper's expression noise: the sketch shows
//! one, λ does not), and projects M_c's feature curves as the sketch. It
//! is written as the maps caricNet reads (L_d, L_m of M0; S_d, S_m of the
//! sketch against the average face) and the λ map it must produce: 64×64,
//! float16, channel-first NPY, streamed to disk.
//!
//! Everything follows from `--seed` and the photos (in the order given):
//! one thread, a PRNG of our own, and per-sample streams keyed by index.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use caric_stages::average_face::AverageFace;
use caric_stages::caric_infer::{Flattener, LAMBDA_RANGE, MAP_SIZE, SketchPoint};
use caric_stages::caric_recon::{CaricRecon, Released};
use caric_stages::expression::{FaceExpression, RigShape, RigWeights};
use caric_stages::shape_rec::FaceFrame;
use caric_stages::sketch::{SideView, View, view_vertices};
use caric_stages::{CurveName, FaceTopology, ShapeRec, ShapeRecOptions};
use glam::Vec3;
use half::f16;
use serde::Serialize;

use crate::neutral_faces::neutral_faces;

/// Which views' sketches to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Views {
    Front,
    Side,
    /// Both, from the same samples (one λ and one M_c for the two).
    Both,
}

impl Views {
    fn list(self) -> Vec<View> {
        match self {
            Views::Front => vec![View::Front],
            Views::Side => vec![View::Side],
            Views::Both => vec![View::Front, View::Side],
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// Photos; every face found in each is a base face.
    #[arg(required = true)]
    pub photos: Vec<PathBuf>,
    /// Output folder; each view's files go to `OUT/<view>/`.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of samples (per view).
    #[arg(long)]
    pub samples: usize,
    /// Seed for every random choice.
    #[arg(long)]
    pub seed: u64,
    #[arg(long, value_enum, default_value = "front")]
    pub view: Views,
    /// Random identity changes of each face and of its mirror image.
    #[arg(long, default_value_t = 8)]
    pub variants: usize,
    /// Share of samples whose sketch shows an expression (random rig
    /// weights put back on the exaggerated neutral face), so that caricNet
    /// learns λ whatever the face's expression.
    #[arg(long, default_value_t = 0.75)]
    pub expressions: f64,
}

/// A random expression: none with probability `1 − share`, else
/// [`EXPRESSION_SHAPES_MAX`] or fewer distinct rig shapes at random weights.
pub(crate) fn random_expression(rng: &mut Rng, share: f64) -> RigWeights {
    if rng.unit() >= share {
        return Vec::new();
    }
    let mut shapes = RigShape::ALL.to_vec();
    (0..=rng.below(EXPRESSION_SHAPES_MAX))
        .map(|_| {
            let shape = shapes.swap_remove(rng.below(shapes.len()));
            (shape, rng.range(EXPRESSION_WEIGHT.0, EXPRESSION_WEIGHT.1) as f32)
        })
        .collect()
}

/// M^e_c: the neutral face (`x0: #V×3`, photo px) exaggerated by `lambda:
/// #V`, the expression `weights` (of `expression`'s rig) put back as a
/// session puts it back; none: M⁰_c.
pub(crate) fn expressed_caricature(
    topology: &FaceTopology,
    recon: &CaricRecon,
    expression: &FaceExpression,
    x0: &[[f64; 3]],
    lambda: &[f64],
    weights: &[(RigShape, f32)],
) -> Result<Vec<[f64; 3]>, String> {
    // A sample's sketch is every curve of its caricature, drawn: every
    // opening is the drawing's, its seam released (as a session releases
    // an opening the user draws).
    let mc = if weights.is_empty() {
        recon.exaggerate_with(lambda, Released::ALL)
    } else {
        let me = expression.face_at(topology, x0, weights);
        recon.exaggerate_expressed(lambda, &recon.expression_target(&me), Released::ALL)
    };
    mc.map_err(|e| e.to_string())
}

/// The λ field's recipe (clamped to caricInfer's `LAMBDA_RANGE`).
const FACTOR_MAX: f64 = 1.8;
const REGION_ACTIVE: f64 = 0.75;
const SIGMA_MM: (f64, f64) = (10.0, 25.0);
const SMOOTH_PASSES: usize = 4;

/// The identity changes' recipe: symmetric pairs of Gaussian RBFs.
const IDENTITY_PAIRS: usize = 4;
const IDENTITY_OFFSET_MM: f64 = 3.0;
const IDENTITY_RADIUS_MM: (f64, f64) = (25.0, 40.0);

/// The expression noise's recipe: one to this many of the rig's shapes,
/// each at a weight uniform in the range.
const EXPRESSION_SHAPES_MAX: usize = 3;
const EXPRESSION_WEIGHT: (f64, f64) = (0.15, 1.0);

/// Purposes of the PRNG streams, so no two draw the same numbers.
const TAG_ASSIGN: u64 = 1;
const TAG_IDENTITY: u64 = 2;
const TAG_SAMPLE: u64 = 3;
const TAG_EXPRESSION: u64 = 4;

/// Where a semantic region's λ bump is centred on the base mesh.
#[derive(Clone, Copy)]
enum Centre {
    Vertex(usize),
    /// The mean of a curve's base vertices.
    Curve(CurveName),
}

/// The paper's semantic regions, centred on MediaPipe vertices (checked on the
/// average face, canonical mm: forehead 151 at y −70, nose tip 4 at z −34,
/// chin 175 at y +77, cheeks 205/425 at x ∓40, mouth 13 between the lips,
/// brows 105/334 at y −55; the subject's right is −x).
const REGIONS: [(&str, Centre); 10] = [
    ("forehead", Centre::Vertex(151)),
    ("nose", Centre::Vertex(4)),
    ("chin", Centre::Vertex(175)),
    ("right_cheek", Centre::Vertex(205)),
    ("left_cheek", Centre::Vertex(425)),
    ("mouth", Centre::Vertex(13)),
    ("right_eye", Centre::Curve(CurveName::RightEye)),
    ("left_eye", Centre::Curve(CurveName::LeftEye)),
    ("right_eyebrow", Centre::Vertex(105)),
    ("left_eyebrow", Centre::Vertex(334)),
];

/// SplitMix64 (Steele, Lea and Flood 2014): tiny, and the same everywhere.
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in 0..n (n ≥ 1), without modulo bias worth noticing at these n.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n - 1)
    }
}

/// The seed of an independent stream for `tag` and `index`.
pub(crate) fn stream(seed: u64, tag: u64, index: u64) -> u64 {
    let a = Rng(seed).next_u64();
    let b = Rng(a ^ tag).next_u64();
    Rng(b ^ index).next_u64()
}

/// One λ bump: `1 + (factor − 1)·exp(−d²/(2σ²))` around `centre`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Bump {
    pub region: &'static str,
    #[serde(skip)]
    pub centre: Vec3,
    pub factor: f32,
    pub sigma_mm: f32,
}

/// The region centres of a face, `base: #468` canonical mm.
pub(crate) fn region_centres(topology: &FaceTopology, base: &[Vec3]) -> Vec<(&'static str, Vec3)> {
    REGIONS
        .iter()
        .map(|&(name, c)| {
            let at = match c {
                Centre::Vertex(v) => base[v],
                Centre::Curve(curve) => {
                    let ids = &topology.base.curve(curve).vertices;
                    ids.iter().map(|&i| base[i]).sum::<Vec3>() / ids.len() as f32
                }
            };
            (name, at)
        })
        .collect()
}

/// A random bump per region, some regions left out: factors log-uniform in
/// [1/1.8, 1.8], σ uniform in [10, 25] mm.
pub(crate) fn random_bumps(rng: &mut Rng, centres: &[(&'static str, Vec3)]) -> Vec<Bump> {
    let mut bumps = Vec::new();
    for &(region, centre) in centres {
        // Every draw is made whether or not the region is used, so each
        // region's numbers do not depend on the others'.
        let active = rng.unit() < REGION_ACTIVE;
        let factor = rng.range(-FACTOR_MAX.ln(), FACTOR_MAX.ln()).exp() as f32;
        let sigma_mm = rng.range(SIGMA_MM.0, SIGMA_MM.1) as f32;
        if active {
            bumps.push(Bump {
                region,
                centre,
                factor,
                sigma_mm,
            });
        }
    }
    bumps
}

/// λ at `points: #V` (canonical mm) before smoothing:
/// `1 + Σ_r (f_r − 1)·exp(−d_r²/(2σ_r²))`.
pub fn raw_lambda(points: &[Vec3], bumps: &[Bump]) -> Vec<f32> {
    points
        .iter()
        .map(|p| {
            1.0 + bumps
                .iter()
                .map(|b| (b.factor - 1.0) * (-p.distance_squared(b.centre) / (2.0 * b.sigma_mm * b.sigma_mm)).exp())
                .sum::<f32>()
        })
        .collect()
}

/// Each vertex's neighbours in `tri2vtx` over `n` vertices.
pub(crate) fn neighbours(tri2vtx: &[[usize; 3]], n: usize) -> Vec<Vec<usize>> {
    let mut nbrs = vec![Vec::new(); n];
    for t in tri2vtx {
        for k in 0..3 {
            nbrs[t[k]].push(t[(k + 1) % 3]);
            nbrs[t[k]].push(t[(k + 2) % 3]);
        }
    }
    nbrs.iter_mut().for_each(|v| {
        v.sort_unstable();
        v.dedup();
    });
    nbrs
}

/// The λ of a sample, `#V'`: the bumps on the refined vertices `points`,
/// smoothed by neighbour averaging, clamped, and rounded to float16 so the
/// stored λ is exactly the one M_c was solved with.
pub(crate) fn lambda_field(points: &[Vec3], bumps: &[Bump], nbrs: &[Vec<usize>]) -> Vec<f32> {
    let mut lambda = raw_lambda(points, bumps);
    for _ in 0..SMOOTH_PASSES {
        lambda = nbrs
            .iter()
            .enumerate()
            .map(|(i, nb)| {
                let mean = if nb.is_empty() {
                    lambda[i]
                } else {
                    nb.iter().map(|&j| lambda[j]).sum::<f32>() / nb.len() as f32
                };
                0.5 * (lambda[i] + mean)
            })
            .collect();
    }
    lambda
        .iter()
        .map(|&l| f16::from_f32(l.clamp(LAMBDA_RANGE.0 as f32, LAMBDA_RANGE.1 as f32)).to_f32())
        .collect()
}

/// `vtx2xyz: #468×3` photo px, the mirror image: vertex i is vertex
/// `mirror[i]` reflected across the canonical x = 0, back through `frame`.
fn mirror_face(vtx2xyz: &[[f32; 3]], mirror: &[usize], frame: &FaceFrame) -> Vec<[f32; 3]> {
    (0..vtx2xyz.len())
        .map(|i| {
            let c = frame.to_canonical(Vec3::from(vtx2xyz[mirror[i]]));
            frame.to_photo(Vec3::new(-c.x, c.y, c.z)).to_array()
        })
        .collect()
}

/// A smooth random identity change of `vtx2xyz: #468×3` (photo px):
/// symmetric pairs of Gaussian RBFs centred on random vertices, with offsets
/// of a few mm and radii of 25–40 mm, in the canonical frame; then scaled
/// about the face centre so the eye centres (means of `eyes`' vertices) stay
/// as far apart as before, which keeps the face's size in the photo.
fn identity_change(vtx2xyz: &[[f32; 3]], frame: &FaceFrame, eyes: [&[usize]; 2], rng: &mut Rng) -> Vec<[f32; 3]> {
    let canon: Vec<Vec3> = vtx2xyz.iter().map(|&p| frame.to_canonical(Vec3::from(p))).collect();
    let mut rbfs = Vec::with_capacity(2 * IDENTITY_PAIRS);
    for _ in 0..IDENTITY_PAIRS {
        let c = canon[rng.below(canon.len())];
        let mut offset = || rng.range(-IDENTITY_OFFSET_MM, IDENTITY_OFFSET_MM) as f32;
        let d = Vec3::new(offset(), offset(), offset());
        let r = rng.range(IDENTITY_RADIUS_MM.0, IDENTITY_RADIUS_MM.1) as f32;
        let flip = Vec3::new(-1.0, 1.0, 1.0);
        rbfs.push((c, d, r));
        rbfs.push((c * flip, d * flip, r));
    }
    let moved: Vec<Vec3> = canon
        .iter()
        .map(|&p| {
            p + rbfs
                .iter()
                .map(|&(c, d, r)| d * (-p.distance_squared(c) / (2.0 * r * r)).exp())
                .sum::<Vec3>()
        })
        .collect();
    let eye_distance = |v: &[Vec3]| {
        let [r, l] = eyes.map(|ids| ids.iter().map(|&i| v[i]).sum::<Vec3>() / ids.len() as f32);
        r.distance(l)
    };
    let k = eye_distance(&canon) / eye_distance(&moved);
    moved.iter().map(|&p| frame.to_photo(p * k).to_array()).collect()
}

#[derive(Debug, Clone, Serialize)]
struct FrameRecord {
    /// The face's x, y, z axes in photo coordinates.
    rotation_columns: [[f32; 3]; 3],
    /// Photo px per canonical mm.
    scale: f32,
    /// The face centre, photo px.
    translation: [f32; 3],
}

impl From<&FaceFrame> for FrameRecord {
    fn from(f: &FaceFrame) -> Self {
        let r = f.rotation;
        Self {
            rotation_columns: [r.x_axis.to_array(), r.y_axis.to_array(), r.z_axis.to_array()],
            scale: f.scale,
            translation: f.translation.to_array(),
        }
    }
}

/// One base face of the set.
#[derive(Debug, Clone, Serialize)]
struct Variant {
    id: usize,
    /// The photo's file name.
    source: String,
    /// Index of the face in that photo (shapeRec's order, largest first).
    face: usize,
    kind: String,
    mirrored: bool,
    /// 1..=K for an identity change, none for the fit or its mirror.
    identity: Option<usize>,
    identity_seed: Option<String>,
    /// Width and height of the photo, px.
    photo_size: [u32; 2],
    /// The rig weights (by MediaPipe name, each ≤ 0) that took the photo's
    /// expression off its face.
    take_off: BTreeMap<&'static str, f32>,
    /// The frame shapeRec fits to `base_vertices`.
    frame: FrameRecord,
    /// `#468×3` photo px; `ShapeRec::subdivide` gives M0.
    base_vertices: Vec<[f32; 3]>,
    /// Samples drawn from this variant.
    samples: usize,
    #[serde(skip)]
    fitted_frame: FaceFrame,
}

#[derive(Serialize)]
struct VariantsFile<'a> {
    format: &'static str,
    seed: u64,
    samples: usize,
    map_size: usize,
    variants: &'a [Variant],
}

#[derive(Serialize)]
struct SampleLine<'a> {
    index: usize,
    source: &'a str,
    face: usize,
    kind: &'a str,
    mirrored: bool,
    identity: Option<usize>,
    variant: usize,
    lambda_seed: String,
    bumps: &'a [Bump],
    /// The sketch's expression: rig weights by MediaPipe name (none: neutral).
    expression: BTreeMap<&'static str, f32>,
}

/// A float16 little-endian NPY v1.0 file whose shape is known up front,
/// written one entry of the first axis at a time.
pub struct NpyWriter {
    out: BufWriter<File>,
    path: PathBuf,
    shape: Vec<usize>,
    written: usize,
}

/// The NPY v1.0 header of a C-order float16 array of `shape`: magic,
/// version, length, and the dict padded with spaces and a final '\n' to a
/// multiple of 64 bytes.
pub fn npy_header(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut dict = format!("{{'descr': '<f2', 'fortran_order': False, 'shape': {tuple}, }}");
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    dict.push('\n');
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    h.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h
}

impl NpyWriter {
    pub fn create(path: &Path, shape: &[usize]) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        out.write_all(&npy_header(shape))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        Ok(Self {
            out,
            path: path.to_owned(),
            shape: shape.to_vec(),
            written: 0,
        })
    }

    /// Appends one entry (`shape[1..]` values, C order), rounded to float16.
    pub fn push(&mut self, values: &[f32]) -> Result<(), String> {
        let want: usize = self.shape[1..].iter().product();
        if values.len() != want || self.written == self.shape[0] {
            return Err(format!(
                "{}: entry {} of {} values, expected {want}",
                self.path.display(),
                self.written,
                values.len()
            ));
        }
        let bytes: Vec<u8> = values.iter().flat_map(|&v| f16::from_f32(v).to_le_bytes()).collect();
        self.out
            .write_all(&bytes)
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))?;
        self.written += 1;
        Ok(())
    }

    /// Checks that every promised entry was written, and flushes.
    pub fn finish(mut self) -> Result<(), String> {
        if self.written != self.shape[0] {
            return Err(format!(
                "{}: {} entries written, header says {}",
                self.path.display(),
                self.written,
                self.shape[0]
            ));
        }
        self.out
            .flush()
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }
}

/// A `size²×C` row-major map as `C×size²` (channel-first).
fn channels_first<const C: usize>(map: &[[f32; C]]) -> Vec<f32> {
    (0..C).flat_map(|c| map.iter().map(move |p| p[c])).collect()
}

/// One view's output files.
struct ViewFiles {
    view: View,
    ld: NpyWriter,
    lm: NpyWriter,
    pos: NpyWriter,
    sd: NpyWriter,
    sm: NpyWriter,
    lambda: NpyWriter,
    lambda_vertex: NpyWriter,
    samples: BufWriter<File>,
    samples_path: PathBuf,
}

impl ViewFiles {
    fn create(dir: &Path, view: View, n: usize, num_vertices: usize) -> Result<Self, String> {
        let dir = dir.join(view.name());
        std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let m = MAP_SIZE;
        let samples_path = dir.join("samples.jsonl");
        let samples =
            File::create(&samples_path).map_err(|e| format!("cannot create {}: {e}", samples_path.display()))?;
        Ok(Self {
            view,
            ld: NpyWriter::create(&dir.join("ld.npy"), &[n, 3, m, m])?,
            lm: NpyWriter::create(&dir.join("lm.npy"), &[n, 1, m, m])?,
            pos: NpyWriter::create(&dir.join("pos.npy"), &[n, 3, m, m])?,
            sd: NpyWriter::create(&dir.join("sd.npy"), &[n, 2, m, m])?,
            sm: NpyWriter::create(&dir.join("sm.npy"), &[n, 1, m, m])?,
            lambda: NpyWriter::create(&dir.join("lambda.npy"), &[n, 1, m, m])?,
            lambda_vertex: NpyWriter::create(&dir.join("lambda_vertex.npy"), &[n, num_vertices])?,
            samples: BufWriter::new(samples),
            samples_path,
        })
    }

    fn finish(mut self) -> Result<(), String> {
        for w in [
            self.ld,
            self.lm,
            self.pos,
            self.sd,
            self.sm,
            self.lambda,
            self.lambda_vertex,
        ] {
            w.finish()?;
        }
        self.samples
            .flush()
            .map_err(|e| format!("cannot write {}: {e}", self.samples_path.display()))
    }
}

/// Wall time per stage.
#[derive(Debug, Default)]
pub struct Timing {
    pub fit: Duration,
    /// M0, its frame and maps, and CaricRecon::new, per variant.
    pub variants: Duration,
    pub lambda: Duration,
    pub exaggerate: Duration,
    pub maps: Duration,
    pub write: Duration,
}

/// What a run made.
#[derive(Debug)]
pub struct Report {
    pub samples: usize,
    pub variants: usize,
    pub variants_used: usize,
    pub elapsed: Duration,
    pub timing: Timing,
}

/// The neutral faces of every photo: (file name, face index, M⁰'s 468 base
/// vertices, frame, photo size, the weights that took its expression off).
type BaseFace = (String, usize, Vec<[f32; 3]>, FaceFrame, [u32; 2], RigWeights);

fn fit_photos(sr: &mut ShapeRec, photos: &[PathBuf]) -> Result<Vec<BaseFace>, String> {
    Ok(neutral_faces(sr, photos)?
        .into_iter()
        .flat_map(|p| {
            let (file, size) = (p.file, p.size);
            p.faces
                .into_iter()
                .enumerate()
                .map(move |(k, f)| (file.clone(), k, f.vtx2xyz, f.frame, size, f.take_off))
        })
        .collect())
}

/// Every variant of every base face: the fit, its mirror, and `k` identity
/// changes of each; frames refitted as shapeRec would fit them.
fn make_variants(sr: &ShapeRec, faces: &[BaseFace], k: usize, seed: u64) -> Result<Vec<Variant>, String> {
    let topology = sr.topology();
    let eyes = [CurveName::RightEye, CurveName::LeftEye].map(|c| topology.base.curve(c).vertices.as_slice());
    let mirror = &topology.mirror;
    let mut variants: Vec<Variant> = Vec::new();
    for (source, face, vtx2xyz, frame, size, take_off) in faces {
        for mirrored in [false, true] {
            let base = if mirrored {
                mirror_face(vtx2xyz, mirror, frame)
            } else {
                vtx2xyz.clone()
            };
            for identity in std::iter::once(None).chain((1..=k).map(Some)) {
                let id = variants.len();
                let identity_seed = identity.map(|_| stream(seed, TAG_IDENTITY, id as u64));
                let vertices = match identity_seed {
                    Some(s) => identity_change(&base, frame, eyes, &mut Rng(s)),
                    None => base.clone(),
                };
                let fitted = sr
                    .frame(&vertices)
                    .ok_or_else(|| format!("{source} face {face}: variant {id} is degenerate"))?;
                let kind = match (mirrored, identity) {
                    (false, None) => "original".to_string(),
                    (true, None) => "mirror".to_string(),
                    (false, Some(i)) => format!("identity {i}"),
                    (true, Some(i)) => format!("mirror identity {i}"),
                };
                variants.push(Variant {
                    id,
                    source: source.clone(),
                    face: *face,
                    kind,
                    mirrored,
                    identity,
                    identity_seed: identity_seed.map(|s| format!("{s:#018x}")),
                    photo_size: *size,
                    take_off: take_off.iter().map(|&(shape, w)| (shape.name(), w)).collect(),
                    frame: FrameRecord::from(&fitted),
                    base_vertices: vertices,
                    samples: 0,
                    fitted_frame: fitted,
                });
            }
        }
    }
    Ok(variants)
}

/// Shares `n` samples among the variants as evenly as possible, the
/// remainder to a seeded random subset.
fn assign_samples(variants: &mut [Variant], n: usize, seed: u64) {
    let v = variants.len();
    let mut order: Vec<usize> = (0..v).collect();
    let mut rng = Rng(stream(seed, TAG_ASSIGN, 0));
    for i in (1..v).rev() {
        order.swap(i, rng.below(i + 1));
    }
    for (rank, &i) in order.iter().enumerate() {
        variants[i].samples = n / v + usize::from(rank < n % v);
    }
}

/// Generates the set described by `args` (see the module docs).
pub fn generate(args: &Args) -> Result<Report, String> {
    if args.samples == 0 {
        return Err("--samples must be at least 1".into());
    }
    if !(0.0..=1.0).contains(&args.expressions) {
        return Err(format!("--expressions {} must be from 0 to 1", args.expressions));
    }
    let start = Instant::now();
    let mut timing = Timing::default();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let faces = fit_photos(&mut sr, &args.photos)?;
    if faces.is_empty() {
        return Err("no face found in any photo".into());
    }
    let topology = sr.topology().clone();
    let mut variants = make_variants(&sr, &faces, args.variants, args.seed)?;
    assign_samples(&mut variants, args.samples, args.seed);
    timing.fit = start.elapsed();

    let refined = &topology.refined;
    let nv = refined.num_vertices();
    let flattener = Flattener::new(&topology);
    let average = AverageFace::bundled(&topology)?;
    let nbrs = neighbours(&refined.tri2vtx, nv);
    let handles = [View::Front, View::Side].map(|v| view_vertices(refined, v));
    let views = args.view.list();
    let mut files: Vec<ViewFiles> = views
        .iter()
        .map(|&v| ViewFiles::create(&args.out, v, args.samples, nv))
        .collect::<Result<_, _>>()?;
    let variants_text = serde_json::to_string(&VariantsFile {
        format: "caricshop.caricnet-variants/1",
        seed: args.seed,
        samples: args.samples,
        map_size: MAP_SIZE,
        variants: &variants,
    })
    .map_err(|e| e.to_string())?;
    for f in &files {
        let path = args.out.join(f.view.name()).join("variants.json");
        std::fs::write(&path, format!("{variants_text}\n"))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    eprintln!(
        "{} base faces, {} variants; {} samples, views {:?}",
        faces.len(),
        variants.len(),
        args.samples,
        views.iter().map(|v| v.name()).collect::<Vec<_>>()
    );

    let gen_start = Instant::now();
    let mut index = 0usize;
    let mut next_report = 0usize;
    let mut variants_used = 0usize;
    for var in variants.iter().filter(|v| v.samples > 0) {
        variants_used += 1;
        let t = Instant::now();
        let frame = var.fitted_frame;
        let mesh = sr.subdivide(&var.base_vertices, &frame, var.photo_size[0], var.photo_size[1]);
        let recon = CaricRecon::new(&topology, &mesh.vtx2xyz, &frame, &handles[0], &handles[1])
            .map_err(|e| format!("variant {}: {e}", var.id))?;
        let expression = FaceExpression::on_neutral(&topology, &var.base_vertices, frame)
            .map_err(|e| format!("variant {}: {e}", var.id))?;
        let x0: Vec<[f64; 3]> = mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
        let (ld, lm) = flattener.laplacian_maps(&mesh.vtx2xyz, &frame);
        let (ld, lm) = (channels_first(&ld), channels_first(&lm));
        let pos = channels_first(&flattener.position_map(&mesh.vtx2xyz, &frame));
        let base_canon: Vec<Vec3> = var
            .base_vertices
            .iter()
            .map(|&p| frame.to_canonical(Vec3::from(p)))
            .collect();
        let centres = region_centres(&topology, &base_canon);
        let points: Vec<Vec3> = mesh.vtx2xyz[..nv]
            .iter()
            .map(|&p| frame.to_canonical(Vec3::from(p)))
            .collect();
        timing.variants += t.elapsed();

        for _ in 0..var.samples {
            let t = Instant::now();
            let lambda_seed = stream(args.seed, TAG_SAMPLE, index as u64);
            let bumps = random_bumps(&mut Rng(lambda_seed), &centres);
            let lambda = lambda_field(&points, &bumps, &nbrs);
            // The ring stays where it is whatever its λ; 1 says so.
            let mut lambda64: Vec<f64> = lambda.iter().map(|&l| f64::from(l)).collect();
            lambda64.resize(recon.num_vertices(), 1.0);
            timing.lambda += t.elapsed();

            let weights = random_expression(
                &mut Rng(stream(args.seed, TAG_EXPRESSION, index as u64)),
                args.expressions,
            );
            let t = Instant::now();
            let mc: Vec<[f32; 3]> = expressed_caricature(&topology, &recon, &expression, &x0, &lambda64, &weights)
                .map_err(|e| format!("sample {index}: {e}"))?
                .iter()
                .map(|p| p.map(|c| c as f32))
                .collect();
            timing.exaggerate += t.elapsed();

            let t = Instant::now();
            let lambda_map = channels_first(&flattener.flatten(&lambda));
            let sketches: Vec<(Vec<f32>, Vec<f32>)> = files
                .iter()
                .map(|f| {
                    let points: Vec<SketchPoint> = handles[usize::from(f.view == View::Side)]
                        .iter()
                        .map(|&v| {
                            let at = match f.view {
                                View::Front => [mc[v][0], mc[v][1]],
                                View::Side => SideView { frame }.project(Vec3::from(mc[v])).to_array(),
                            };
                            SketchPoint { vtx: v, at }
                        })
                        .collect();
                    // The drawn points' depth is M0's, as it is when a person
                    // sketches over the photo.
                    let (sd, sm) = flattener.sketch_maps(f.view, &points, &mesh.vtx2xyz, &frame, &average.refined);
                    (channels_first(&sd), channels_first(&sm))
                })
                .collect();
            timing.maps += t.elapsed();

            let t = Instant::now();
            let line = serde_json::to_string(&SampleLine {
                index,
                source: &var.source,
                face: var.face,
                kind: &var.kind,
                mirrored: var.mirrored,
                identity: var.identity,
                variant: var.id,
                lambda_seed: format!("{lambda_seed:#018x}"),
                bumps: &bumps,
                expression: weights.iter().map(|&(shape, w)| (shape.name(), w)).collect(),
            })
            .map_err(|e| e.to_string())?;
            for (f, (sd, sm)) in files.iter_mut().zip(&sketches) {
                f.ld.push(&ld)?;
                f.lm.push(&lm)?;
                f.pos.push(&pos)?;
                f.sd.push(sd)?;
                f.sm.push(sm)?;
                f.lambda.push(&lambda_map)?;
                f.lambda_vertex.push(&lambda)?;
                writeln!(f.samples, "{line}").map_err(|e| format!("cannot write {}: {e}", f.samples_path.display()))?;
            }
            timing.write += t.elapsed();
            index += 1;
        }
        if index >= next_report || index == args.samples {
            let secs = gen_start.elapsed().as_secs_f64();
            eprintln!(
                "{index}/{} samples, {:.0} per minute",
                args.samples,
                index as f64 / secs.max(1e-9) * 60.0
            );
            next_report = index + args.samples.div_ceil(20);
        }
    }
    for f in files {
        f.finish()?;
    }
    Ok(Report {
        samples: index,
        variants: variants.len(),
        variants_used,
        elapsed: start.elapsed(),
        timing,
    })
}

pub fn run(args: &Args) -> Result<(), String> {
    let r = generate(args)?;
    let per_min = |d: Duration| r.samples as f64 / d.as_secs_f64().max(1e-9) * 60.0;
    let t = &r.timing;
    let ms = |d: Duration| d.as_secs_f64() * 1e3 / r.samples as f64;
    eprintln!(
        "wrote {} samples from {} of {} variants to {} in {:.1} s: {:.0} samples per minute",
        r.samples,
        r.variants_used,
        r.variants,
        args.out.display(),
        r.elapsed.as_secs_f64(),
        per_min(r.elapsed)
    );
    eprintln!(
        "per sample: fit {:.2} ms, variants {:.2} ms, λ {:.2} ms, exaggerate {:.2} ms, maps {:.2} ms, write {:.2} ms",
        ms(t.fit),
        ms(t.variants),
        ms(t.lambda),
        ms(t.exaggerate),
        ms(t.maps),
        ms(t.write)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_stages::face_topology::NUM_BASE_VERTICES;

    /// `(shape, values)` of a float16 NPY file as [`NpyWriter`] writes it.
    fn read_npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0, "header padded to 64 bytes");
        let dict = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
        assert!(dict.ends_with('\n') && dict.contains("'descr': '<f2'") && dict.contains("'fortran_order': False"));
        let inner = dict.split("'shape': (").nth(1).unwrap().split(')').next().unwrap();
        let shape: Vec<usize> = inner
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect();
        let data = &bytes[10 + len..];
        assert_eq!(
            data.len(),
            2 * shape.iter().product::<usize>(),
            "{}: data matches the header",
            path.display()
        );
        (
            shape,
            data.chunks_exact(2)
                .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
        )
    }

    /// `(S_d, S_m)` channel-first, from a variant's record in variants.json
    /// and a sample's stored λ (`#V'`), as evaluation would rebuild them.
    fn rebuild_sketch(
        sr: &ShapeRec,
        flat: &Flattener,
        avg: &AverageFace,
        var: &serde_json::Value,
        sample: &serde_json::Value,
        lambda: &[f32],
        view: View,
    ) -> (Vec<f32>, Vec<f32>) {
        let v3 = |v: &serde_json::Value| {
            Vec3::from_slice(
                &v.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap() as f32)
                    .collect::<Vec<_>>(),
            )
        };
        let f = &var["frame"];
        let cols = f["rotation_columns"].as_array().unwrap();
        let frame = FaceFrame {
            rotation: glam::Mat3::from_cols(v3(&cols[0]), v3(&cols[1]), v3(&cols[2])),
            scale: f["scale"].as_f64().unwrap() as f32,
            translation: v3(&f["translation"]),
        };
        let base: Vec<[f32; 3]> = var["base_vertices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| v3(p).to_array())
            .collect();
        let size = var["photo_size"].as_array().unwrap();
        let mesh = sr.subdivide(
            &base,
            &frame,
            size[0].as_u64().unwrap() as u32,
            size[1].as_u64().unwrap() as u32,
        );
        let topo = sr.topology();
        let handles = [View::Front, View::Side].map(|v| view_vertices(&topo.refined, v));
        let recon = CaricRecon::new(topo, &mesh.vtx2xyz, &frame, &handles[0], &handles[1]).unwrap();
        let mut l: Vec<f64> = lambda.iter().map(|&x| f64::from(x)).collect();
        l.resize(recon.num_vertices(), 1.0);
        let weights: RigWeights = sample["expression"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(name, w)| (RigShape::from_name(name).unwrap(), w.as_f64().unwrap() as f32))
            .collect();
        let expression = FaceExpression::on_neutral(topo, &base, frame).unwrap();
        let x0: Vec<[f64; 3]> = mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
        let mc = expressed_caricature(topo, &recon, &expression, &x0, &l, &weights).unwrap();
        let points: Vec<SketchPoint> = handles[usize::from(view == View::Side)]
            .iter()
            .map(|&v| {
                let p = Vec3::from(mc[v].map(|c| c as f32));
                let at = if view == View::Front {
                    [p.x, p.y]
                } else {
                    SideView { frame }.project(p).to_array()
                };
                SketchPoint { vtx: v, at }
            })
            .collect();
        let (sd, sm) = flat.sketch_maps(view, &points, &mesh.vtx2xyz, &frame, &avg.refined);
        (channels_first(&sd), channels_first(&sm))
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("caricnet-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn npy_writer_round_trips() {
        let dir = temp_dir("npy");
        let path = dir.join("a.npy");
        let values: Vec<f32> = (0..2 * 3 * 5).map(|i| (i as f32 - 7.0) * 0.37).collect();
        let mut w = NpyWriter::create(&path, &[2, 3, 5]).unwrap();
        w.push(&values[..15]).unwrap();
        assert!(w.push(&values[..14]).is_err(), "a wrong-sized entry is refused");
        w.push(&values[15..]).unwrap();
        assert!(w.push(&values[..15]).is_err(), "no more entries than the header says");
        w.finish().unwrap();
        let (shape, back) = read_npy(&path);
        assert_eq!(shape, vec![2, 3, 5]);
        for (a, b) in values.iter().zip(&back) {
            assert_eq!(*b, f16::from_f32(*a).to_f32());
            assert!((a - b).abs() <= a.abs() * 1e-3);
        }
        // A short file is an error, not a silently wrong header.
        let mut w = NpyWriter::create(&dir.join("b.npy"), &[2, 4]).unwrap();
        w.push(&[1.0; 4]).unwrap();
        assert!(w.finish().is_err());
        assert!(npy_header(&[7]).windows(4).any(|s| s == b"(7,)"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn lambda_is_one_far_away_and_the_factor_at_a_lone_centre() {
        let topo = FaceTopology::bundled().unwrap();
        let avg = AverageFace::bundled(&topo).unwrap();
        let base: Vec<Vec3> = avg.base.iter().map(|&p| Vec3::from(p)).collect();
        let points: Vec<Vec3> = avg.refined.iter().map(|&p| Vec3::from(p)).collect();
        let centres = region_centres(&topo, &base);
        let nbrs = neighbours(&topo.refined.tri2vtx, points.len());
        let far = [Vec3::new(0.0, 0.0, 500.0), Vec3::new(300.0, -300.0, 0.0)];
        for s in 0..50 {
            let bumps = random_bumps(&mut Rng(stream(9, TAG_SAMPLE, s)), &centres);
            for b in &bumps {
                assert!((1.0 / 1.8 - 1e-5..=1.8 + 1e-5).contains(&b.factor) && (10.0..=25.0).contains(&b.sigma_mm));
            }
            assert!(
                raw_lambda(&far, &bumps).iter().all(|&l| (l - 1.0).abs() < 1e-6),
                "1 far from every centre"
            );
            // Alone, a region's bump is its factor at its centre and near it.
            for b in &bumps {
                let lone = raw_lambda(
                    &[b.centre, b.centre + Vec3::new(1.0, 0.0, 0.0)],
                    std::slice::from_ref(b),
                );
                assert!((lone[0] - b.factor).abs() < 1e-6);
                assert!((lone[1] - b.factor).abs() < 0.01 * (b.factor - 1.0).abs().max(1e-3));
            }
            let lambda = lambda_field(&points, &bumps, &nbrs);
            assert_eq!(lambda.len(), topo.refined.num_vertices());
            assert!(
                lambda
                    .iter()
                    .all(|l| l.is_finite() && (LAMBDA_RANGE.0 as f32..=LAMBDA_RANGE.1 as f32).contains(l))
            );
        }
        // Regions sit where their names say (canonical mm, subject's right −x).
        let at = |name: &str| centres.iter().find(|c| c.0 == name).unwrap().1;
        assert!(at("forehead").y < at("right_eyebrow").y && at("right_eyebrow").y < at("right_eye").y);
        assert!(at("right_eye").y < at("nose").y && at("nose").y < at("mouth").y && at("mouth").y < at("chin").y);
        assert!(at("nose").z < at("mouth").z, "the nose tip is nearest the camera");
        assert!(at("right_cheek").x < -30.0 && at("left_cheek").x > 30.0 && at("right_eye").x < -25.0);
    }

    #[test]
    fn expressions_are_none_or_up_to_three_distinct_shapes_in_range() {
        let mut counts = [0usize; EXPRESSION_SHAPES_MAX + 1];
        for i in 0..400 {
            let w = random_expression(&mut Rng(stream(1, TAG_EXPRESSION, i)), 0.75);
            counts[w.len()] += 1;
            for (k, &(shape, x)) in w.iter().enumerate() {
                assert!(w[..k].iter().all(|&(s, _)| s != shape), "{w:?}");
                assert!(
                    (EXPRESSION_WEIGHT.0..EXPRESSION_WEIGHT.1).contains(&f64::from(x)),
                    "{w:?}"
                );
            }
        }
        // About a quarter neutral, the rest spread over one to three shapes.
        assert!((70..130).contains(&counts[0]), "{counts:?}");
        assert!(counts[1..].iter().all(|&c| c > 60), "{counts:?}");
        assert!(random_expression(&mut Rng(7), 0.0).is_empty());
    }

    #[test]
    fn a_small_run_writes_consistent_files_and_is_deterministic() {
        let photo = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/obama.jpg"));
        let dir = temp_dir("run");
        let args = |out: &str, seed: u64| Args {
            photos: vec![photo.clone()],
            out: dir.join(out),
            samples: 3,
            seed,
            view: Views::Both,
            variants: 1,
            expressions: 1.0,
        };
        let r = generate(&args("a", 5)).unwrap();
        assert_eq!(
            (r.samples, r.variants, r.variants_used),
            (3, 4, 3),
            "fit, mirror and one identity change of each"
        );
        let sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
        let topo = sr.topology().clone();
        let flat = Flattener::new(&topo);
        let avg = AverageFace::bundled(&topo).unwrap();
        let nv = topo.refined.num_vertices();
        let m = MAP_SIZE;
        for view in ["front", "side"] {
            let d = dir.join("a").join(view);
            let want = [("ld", 3), ("lm", 1), ("pos", 3), ("sd", 2), ("sm", 1), ("lambda", 1)];
            for (name, c) in want {
                assert_eq!(
                    read_npy(&d.join(format!("{name}.npy"))).0,
                    vec![3, c, m, m],
                    "{view}/{name}"
                );
            }
            let (shape, lv) = read_npy(&d.join("lambda_vertex.npy"));
            assert_eq!(shape, vec![3, nv]);
            let (_, maps) = read_npy(&d.join("lambda.npy"));
            for s in 0..3 {
                let map: Vec<[f32; 1]> = maps[s * m * m..(s + 1) * m * m].iter().map(|&v| [v]).collect();
                let back = flat.sample(&map);
                let truth = &lv[s * nv..(s + 1) * nv];
                // The file holds the flattening of the stored λ, up to float16.
                let exact = flat.sample(&flat.flatten(truth));
                let f16_err = back
                    .iter()
                    .zip(&exact)
                    .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
                    .fold(0.0, f32::max);
                assert!(f16_err < 2e-3, "λ map differs from λ's flattening by {f16_err}");
                // And the map gives λ back as well as the 64² round trip can:
                // the inner lips, 8 mm apart in 3D but 0.2 px apart in UV, are
                // its worst vertices.
                let err: Vec<f32> = back.iter().zip(truth).map(|(a, b)| (a - b).abs()).collect();
                let mean = err.iter().sum::<f32>() / nv as f32;
                let max = err.iter().copied().fold(0.0, f32::max);
                eprintln!("{view} sample {s}: λ map → vertices: mean {mean:.4}, max {max:.4}");
                assert!(mean < 0.006 && max < 0.35, "mean {mean}, max {max}");
            }
            // The sketch moved: M_c's curves are not the average face's.
            let (_, sm) = read_npy(&d.join("sm.npy"));
            assert!(sm.iter().any(|&v| v > 0.5) && sm.iter().all(|v| v.is_finite() && *v >= 0.0));
            let lines = std::fs::read_to_string(d.join("samples.jsonl")).unwrap();
            assert_eq!(lines.lines().count(), 3);
            let first: serde_json::Value = serde_json::from_str(lines.lines().next().unwrap()).unwrap();
            assert_eq!(first["source"], "obama.jpg");
            let variants: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.join("variants.json")).unwrap()).unwrap();
            assert_eq!(variants["variants"].as_array().unwrap().len(), 4);
            assert_eq!(
                variants["variants"][0]["base_vertices"].as_array().unwrap().len(),
                NUM_BASE_VERTICES
            );
            // variants.json and lambda_vertex rebuild M0, M_c and so the sketch maps.
            let (_, sd) = read_npy(&d.join("sd.npy"));
            let view = if view == "front" { View::Front } else { View::Side };
            for (s, line) in lines.lines().enumerate() {
                let sample: serde_json::Value = serde_json::from_str(line).unwrap();
                let var = &variants["variants"][sample["variant"].as_u64().unwrap() as usize];
                let (sd_file, sm_file) = (&sd[s * 2 * m * m..(s + 1) * 2 * m * m], &sm[s * m * m..(s + 1) * m * m]);
                assert!(!sample["expression"].as_object().unwrap().is_empty(), "{sample}");
                let (sd_new, sm_new) = rebuild_sketch(&sr, &flat, &avg, var, &sample, &lv[s * nv..(s + 1) * nv], view);
                let f16s = |v: &[f32]| v.iter().map(|&x| f16::from_f32(x)).collect::<Vec<_>>();
                assert_eq!(f16s(sd_file), f16s(&sd_new), "{view:?} sample {s}: S_d rebuilt");
                assert_eq!(f16s(sm_file), f16s(&sm_new), "{view:?} sample {s}: S_m rebuilt");
            }
        }
        generate(&args("b", 5)).unwrap();
        generate(&args("c", 6)).unwrap();
        for name in ["ld", "lm", "sd", "sm", "lambda", "lambda_vertex"] {
            let file = |run: &str| std::fs::read(dir.join(run).join("front").join(format!("{name}.npy"))).unwrap();
            assert_eq!(file("a"), file("b"), "{name}: same seed, same bytes");
            if name != "ld" && name != "lm" {
                assert_ne!(file("a"), file("c"), "{name}: another seed, other samples");
            }
        }
        for name in ["samples.jsonl", "variants.json"] {
            let file = |run: &str| std::fs::read(dir.join(run).join("side").join(name)).unwrap();
            assert_eq!(file("a"), file("b"));
            assert_ne!(file("a"), file("c"));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

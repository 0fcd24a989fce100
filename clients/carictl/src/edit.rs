//! `carictl edit PHOTO --script SESSION.jsonl [--json] [--overlay OUT.png]
//! [--side OUT.png] [--mesh OUT.obj] [--out OUT.png] [--stages DIR]
//! [--compare DIR]`: replays a recorded session's edits on the photo without
//! a daemon, reports the exaggerated face and synthesizes the caricature.
//!
//! A refused event (a stroke the sketch engine rejects) is reported on
//! stderr with its line and reason and the rest still apply, as in a live
//! session. Exit codes: 0 when every event applied, 3 when some were
//! refused, 2 when the photo has no face, 1 on any other error.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use caric_geometry::obj;
use caric_imaging::decode_photo;
use caric_stages::caric_infer::{CaricNet, CaricNetContext, caricnet};
use caric_stages::expression::{BlendshapeNet, blendshapes, neutral_of_fit};
use caric_stages::refinement::{AUTO_MOUTH, MouthFill, Refinement};
use caric_stages::session::{self, OpenError, Session};
use caric_stages::{FaceChoice, ShapeRec, ShapeRecOptions};

use caric_stages::detail_enhance::{self, DetailNet};

use crate::edit_outputs;
use crate::report::{self, FitJson, GREEN, GREY, ImageJson, OutputArgs};

#[derive(clap::Args)]
pub struct EditArgs {
    /// The photo the session was recorded on.
    photo: PathBuf,
    /// The recorded session (caricshop session format, version 1 or 2).
    #[arg(long, value_name = "SESSION.jsonl")]
    script: PathBuf,
    #[command(flatten)]
    report: OutputArgs,
    /// Write M_c, the subdivided mesh with its anchor ring, as OBJ with UVs.
    #[arg(long, value_name = "OUT.obj")]
    mesh: Option<PathBuf>,
    /// Where λ comes from: `caricnet` (the network; it beats naiveDeform on
    /// held-out faces, models/caricnet/REPORT.md) or `naive` (λ = 1, handle
    /// deformation alone).
    #[arg(long, value_enum, default_value_t = Infer::Caricnet)]
    caricinfer: Infer,
    /// The caricNet model (with `--caricinfer caricnet`).
    #[arg(long, value_name = "MODEL.onnx", default_value_os_t = caricnet::default_path())]
    caricnet: PathBuf,
    /// Synthesize the caricature photo (I_c) at the photo's resolution and
    /// write it here.
    #[arg(long, value_name = "OUT.png")]
    out: Option<PathBuf>,
    /// Also write every intermediate image of the synthesis into DIR.
    #[arg(long, value_name = "DIR")]
    stages: Option<PathBuf>,
    /// Write the paper's two baselines beside the result into DIR:
    /// 2D-Warping (the sketch's curves alone drive an image warp) and
    /// 3D-Warping (I^b_c alone).
    #[arg(long, value_name = "DIR")]
    compare: Option<PathBuf>,
    /// Refinement (§6.2): fill the mouth's opening with this bundled
    /// mouth-interior template (`obama`, `obama3`, `astronaut`; see
    /// models/mouth/README.md); `auto` (the default): with the first of
    /// them where the caricature opens a mouth the photo has closed; `none`:
    /// not at all. Instead of the script's last `mouth` record, if it has
    /// one.
    #[arg(long, value_name = "TEMPLATE")]
    mouth: Option<String>,
    /// Refinement (§6.2): deform an ear, given as JSON
    /// `{"traced": [[x, y], ...], "redrawn": [[x, y], ...]}` in photo pixels
    /// (its outline as traced, and as redrawn). Instead of the script's last
    /// `ear` record, if it has one.
    #[arg(long, value_name = "EAR.json")]
    ear: Option<PathBuf>,
    /// The detailNet model (synthesis).
    #[arg(long, value_name = "MODEL.onnx", default_value_os_t = detail_enhance::default_path())]
    detailnet: PathBuf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Infer {
    Naive,
    Caricnet,
}

enum Outcome {
    NoFace,
    Applied { refused: usize },
}

pub fn run(args: &EditArgs) -> ExitCode {
    match edit(args) {
        Ok(Outcome::NoFace) => {
            eprintln!("carictl: no face found in {}", args.photo.display());
            ExitCode::from(2)
        }
        Ok(Outcome::Applied { refused: 0 }) => ExitCode::SUCCESS,
        Ok(Outcome::Applied { refused }) => {
            eprintln!("carictl: {refused} event(s) refused");
            ExitCode::from(3)
        }
        Err(msg) => {
            eprintln!("carictl: {msg}");
            ExitCode::from(1)
        }
    }
}

fn edit(args: &EditArgs) -> Result<Outcome, String> {
    // The model first: a bad model file is reported before any work.
    let net = match args.caricinfer {
        Infer::Naive => None,
        Infer::Caricnet => Some(CaricNet::load(&args.caricnet).map_err(|e| e.to_string())?),
    };
    let synthesize = args.out.is_some() || args.stages.is_some() || args.compare.is_some();
    let detailnet = synthesize
        .then(|| DetailNet::load(&args.detailnet))
        .transpose()
        .map_err(|e| e.to_string())?;
    // Refinements are checked before any work, like the models.
    let mouth = args.mouth.as_deref().map(edit_outputs::mouth_fill).transpose()?;
    let ear = args.ear.as_deref().map(edit_outputs::read_ear).transpose()?;
    if !synthesize && (mouth.as_ref().is_some_and(|m| *m != MouthFill::Auto) || ear.is_some()) {
        return Err("--mouth and --ear refine the synthesized photo: give --out, --stages or --compare too".into());
    }
    let script = caric_session::read(&args.script).map_err(|e| format!("{}: {e}", args.script.display()))?;
    let bytes = std::fs::read(&args.photo).map_err(|e| format!("cannot read {}: {e}", args.photo.display()))?;
    if caric_session::sha256_hex(&bytes) != script.photo.sha256 {
        return Err(format!(
            "{} is not the photo {} was recorded on ({})",
            args.photo.display(),
            args.script.display(),
            script.photo.path.display()
        ));
    }
    let photo = decode_photo(&bytes, args.report.limits()).map_err(|e| format!("{}: {e}", args.photo.display()))?;
    let mut shape_rec = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let fits = shape_rec.run(&photo).map_err(|e| e.to_string())?;
    let choice = FaceChoice {
        index: script.face,
        bbox: script.face_box,
    };
    let topology = shape_rec.topology().clone();
    let infer = match net {
        None => session::Infer::Naive,
        Some(net) => session::Infer::CaricNet(net, Arc::new(CaricNetContext::bundled(&topology)?)),
    };
    let blendshapes = BlendshapeNet::load(&blendshapes::default_path()).map_err(|e| e.to_string())?;
    let (mut session, chosen) = match Session::on_face(
        topology.clone(),
        fits,
        &choice,
        photo.width(),
        photo.height(),
        infer,
        Some(&blendshapes),
    ) {
        Ok(opened) => opened,
        Err(OpenError::NoFace) => return Ok(Outcome::NoFace),
        Err(e) => return Err(format!("{}: {e}", args.script.display())),
    };
    let fit = session.fit().clone();
    let replayed = session.replay(&script);
    for (line, e) in &replayed.refused {
        eprintln!("carictl: {}: line {line}: refused: {e}", args.script.display());
    }
    let refused = replayed.refused.len();
    // The flags first, then what the script chose last.
    let mouth = match mouth {
        Some(m) => m,
        None => edit_outputs::mouth_fill(replayed.mouth.as_deref().unwrap_or(AUTO_MOUTH))?,
    };
    let refine = Refinement {
        mouth,
        ear: ear.or(replayed.ear),
    };
    let mc = session.mesh();
    if args.report.json {
        // M_c's expression and neutral face, read as the photo's are (a
        // single-pass fit has no irises to read them with).
        let expression = match fit.landmarks.irises.is_empty() {
            true => None,
            false => {
                Some(neutral_of_fit(&topology, &fit.with_caricature(mc), &blendshapes).map_err(|e| e.to_string())?)
            }
        };
        let out = FitJson {
            image: ImageJson {
                width: photo.width(),
                height: photo.height(),
            },
            faces: vec![report::face_json(
                &topology,
                &fit,
                mc,
                expression.as_ref().map(|(m0, px)| (&m0.photo, &px[..])),
            )],
        };
        report::print(&report::to_json(&out)?)?;
    } else {
        let n = script
            .events
            .iter()
            .filter(|e| !matches!(e, caric_session::Event::Exaggerate { .. }))
            .count();
        report::print(&format!(
            "{}: applied {} of {n} event(s) to face {}\n",
            args.script.display(),
            n - refused,
            chosen
        ))?;
    }
    if let Some(path) = &args.report.overlay {
        let mut canvas = photo.clone();
        report::draw_front(&mut canvas, &topology, &fit, &fit.mesh.vtx2xyz, GREY, false);
        report::draw_front(&mut canvas, &topology, &fit, mc, GREEN, false);
        report::save(&canvas, path)?;
    }
    if let Some(path) = &args.report.side {
        let mut canvas = report::side_canvas(photo.width(), photo.height());
        report::draw_side(&mut canvas, &topology, &fit, &fit.mesh.vtx2xyz, GREY);
        report::draw_side(&mut canvas, &topology, &fit, mc, [20, 60, 200]);
        report::save(&canvas, path)?;
    }
    if let Some(path) = &args.mesh {
        let uv = topology.skirted_vtx2uv();
        let text = obj(mc, &uv, &topology.skirted_tri2vtx());
        std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(detailnet) = &detailnet {
        let outputs = edit_outputs::Outputs {
            out: args.out.as_deref(),
            stages: args.stages.as_deref(),
            compare: args.compare.as_deref(),
            refine,
        };
        edit_outputs::write(&outputs, &mut session, &photo, detailnet)?;
    }
    Ok(Outcome::Applied { refused })
}

//! Benchmark of caricRecon and of the sketch stage on the real fitted face of
//! `tests/fixtures/obama.jpg` (skirted mesh): the per-photo factorization,
//! the per-stroke solves, the sketch engine's strokes, whole session events
//! and the replay of `tests/scripts/obama_widen_jaw.jsonl`; medians over
//! interleaved rounds, printed as Markdown tables for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench caric_recon [-- ROUNDS [PHOTO_ROUNDS]]`
//! (defaults 300 and 40: rounds of the per-event steps and of the per-photo
//! ones, each after a tenth as many warm-up rounds).

use std::cell::RefCell;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use caric_geometry::{Cholesky, MinQuadWithFixed, bilaplacian, cotmatrix};
use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::average_face::AverageFace;

use caric_stages::caric_infer::{CaricNet, CaricNetContext, FaceCaricNet, Flattener, SketchPoint, caricnet};
use caric_stages::caric_recon::{CaricRecon, Released, VertexTarget};
use caric_stages::session::{Infer, Session, SessionEvent};
use caric_stages::sketch::{SideView, Sketch, View, front_curves, side_curves, view_curves, view_vertices};
use caric_stages::{CurveName, FaceFit, FaceTopology, ShapeRec, ShapeRecOptions};
use glam::{DVec3, Vec3};

mod common;
use common::{Step, ms, nose_bump, print_table, time_round_robin, timed};

/// One event of the erase + draw + undo + undo cycle on the shared session.
fn apply_step<'a>(session: &'a RefCell<Session>, event: &'a SessionEvent) -> Box<dyn FnMut() -> f64 + 'a> {
    timed(move || {
        std::hint::black_box(session.borrow_mut().apply(event).unwrap());
    })
}

fn f64s(p: [f32; 3]) -> [f64; 3] {
    p.map(f64::from)
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let rounds = args.first().copied().unwrap_or(300);
    let photo_rounds = args.get(1).copied().unwrap_or(40);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let photo = read_photo(&root.join("tests/fixtures/obama.jpg"), PhotoLimits::default()).unwrap();
    let (w, h) = (photo.width(), photo.height());
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit: FaceFit = sr.run(&photo).unwrap().remove(0);
    let topo: Arc<FaceTopology> = sr.topology().clone();
    let level = &topo.refined;
    let tri2vtx = topo.skirted_tri2vtx();
    let x0: Vec<[f64; 3]> = fit.mesh.vtx2xyz.iter().map(|&p| f64s(p)).collect();
    let num_vtx = x0.len();
    let ring: Vec<usize> = (level.num_vertices()..topo.num_skirted_vertices()).collect();
    let (front_handles, side_handles) = (view_vertices(level, View::Front), view_vertices(level, View::Side));
    let recon = CaricRecon::new(&topo, &fit.mesh.vtx2xyz, &fit.frame, &front_handles, &side_handles).unwrap();

    let lambda = nose_bump(&fit, 0.5, 8.0);
    let lambda32: Vec<f32> = lambda.iter().map(|&l| l as f32).collect();
    let flattener = Flattener::new(&topo);
    let average = AverageFace::bundled(&topo).unwrap();
    let context = Arc::new(CaricNetContext {
        flattener: Arc::new(Flattener::new(&topo)),
        average: Arc::new(average.clone()),
    });
    let net = CaricNet::load(&caricnet::default_path()).unwrap();
    let face_net = RefCell::new(FaceCaricNet::new(net, context, &fit.mesh.vtx2xyz, fit.frame));
    let net_lambda = RefCell::new(vec![1.0f64; fit.mesh.vtx2xyz.len()]);
    // The front sketch as caricNet reads it: every curve point of M0.
    let sketch_points: Vec<SketchPoint> = view_curves(&topo.refined, View::Front)
        .iter()
        .flat_map(|(_, c)| c.vertices.clone())
        .map(|v| SketchPoint {
            vtx: v,
            at: [fit.mesh.vtx2xyz[v][0], fit.mesh.vtx2xyz[v][1]],
        })
        .collect();
    let me = recon.exaggerate(&lambda).unwrap();
    // Front targets: the nose outline of M^e_c scaled 1.2 about its centre.
    let nose = &level.curve(CurveName::Nose).vertices;
    let c = nose.iter().map(|&v| DVec3::from(me[v])).sum::<DVec3>() / nose.len() as f64;
    let front_targets: Vec<VertexTarget> = nose
        .iter()
        .map(|&v| VertexTarget {
            vtx: v,
            target: [c.x + 1.2 * (me[v][0] - c.x), c.y + 1.2 * (me[v][1] - c.y)],
        })
        .collect();
    let front = recon.deform(&me, View::Front, &front_targets).unwrap();
    // Side targets: the profile of the front-deformed mesh, the nose pulled
    // forward by up to 8 mm (the same bump: (λ − 1) / 0.5).
    let side_view = SideView { frame: fit.frame };
    let profile = view_curves(level, View::Side)
        .into_iter()
        .find(|(k, _)| *k == "profile")
        .unwrap()
        .1
        .vertices;
    let pull = 8.0 * f64::from(fit.frame.scale);
    let side_targets: Vec<VertexTarget> = profile
        .iter()
        .map(|&v| {
            let p32 = front[v].map(|c| c as f32);
            let q = side_view.project(Vec3::from(p32));
            VertexTarget {
                vtx: v,
                target: [f64::from(q.x) - pull * 2.0 * (lambda[v] - 1.0), f64::from(q.y)],
            }
        })
        .collect();
    let mc = recon.deform(&front, View::Side, &side_targets).unwrap();
    let mc32: Vec<[f32; 3]> = mc.iter().map(|p| p.map(|c| c as f32)).collect();

    // The typical strokes: the widen-jaw script's first erase and draw; and
    // the extreme edit's, which erase the whole nose and redraw it (the
    // loop's start and direction searched).
    let first_strokes = |name: &str| {
        let script = caric_session::read(&root.join("tests/scripts").join(name)).unwrap();
        let events: Vec<SessionEvent> = script.events.iter().filter_map(SessionEvent::from_recorded).collect();
        let (SessionEvent::Stroke { stroke: erase, .. }, SessionEvent::Stroke { stroke: draw, .. }) =
            (&events[0], &events[1])
        else {
            panic!("{name} starts with an erase and a draw");
        };
        (events.clone(), erase.clone(), draw.clone())
    };
    let (events, erase, draw) = first_strokes("obama_widen_jaw.jsonl");
    let (erase, draw) = (&erase, &draw);
    let (_, loop_erase, loop_draw) = first_strokes("obama_extreme.jsonl");
    let fresh = Session::new(topo.clone(), fit.clone(), w, h, Infer::Naive, None).unwrap();
    let fresh_sketch: Sketch = fresh.sketch(View::Front).clone();
    let mut erased_sketch = fresh_sketch.clone();
    erased_sketch.apply(erase).unwrap();
    let mut loop_erased = fresh_sketch.clone();
    loop_erased.apply(&loop_erase).unwrap();
    assert!(
        loop_erased.curves().iter().any(|c| c.erased.iter().all(|&e| e)),
        "obama_extreme.jsonl's first stroke erases a whole curve"
    );
    let erased_points = erased_sketch
        .curves()
        .iter()
        .map(|c| c.erased.iter().filter(|&&e| e).count())
        .sum::<usize>();
    erased_sketch.clone().apply(draw).unwrap();
    let mut rebase_front = fresh_sketch.clone();
    let mut rebase_side = fresh.sketch(View::Side).clone();
    let session = RefCell::new(fresh);
    let cycle = [
        events[0].clone(),
        events[1].clone(),
        SessionEvent::Undo,
        SessionEvent::Undo,
    ];
    let mut draw_timings = Vec::new();
    {
        // Once through: the cycle applies and brings the session back to M0.
        let mut s = session.borrow_mut();
        for (k, e) in cycle.iter().enumerate() {
            let t = s.apply(e).unwrap();
            if k == 1 {
                draw_timings.push(t);
            }
        }
        let worst = s
            .mesh()
            .iter()
            .zip(&fit.mesh.vtx2xyz)
            .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f32::max))
            .fold(0.0, f32::max);
        assert!(
            worst < 1e-3,
            "erase + draw + undo + undo left the mesh {worst} px from M0"
        );
    }

    println!(
        "caricRecon and sketch on obama.jpg ({w}×{h}): {num_vtx} vertices ({} refined + {} ring), {} triangles; \
         {} front handles, {} side handles, {} seam pairs",
        level.num_vertices(),
        ring.len(),
        tri2vtx.len(),
        recon.handle_vertices(View::Front).len(),
        recon.handle_vertices(View::Side).len(),
        recon.num_seam_pairs(),
    );
    println!(
        "front targets: nose outline ×1.2 ({} vertices); side targets: profile, nose up to 8 mm forward ({} vertices); \
         typical erase: {} samples, {erased_points} points erased; typical draw: {} samples",
        front_targets.len(),
        side_targets.len(),
        erase.samples.len(),
        draw.samples.len(),
    );
    println!();

    // --- per photo ------------------------------------------------------------
    let a = bilaplacian(&cotmatrix(&x0, &tri2vtx)).unwrap();
    let known_front: Vec<usize> = ring.iter().chain(recon.handle_vertices(View::Front)).copied().collect();
    let mut steps: Vec<Step> = vec![
        (
            "cotangent Laplacian + LᵀL",
            timed(|| drop(bilaplacian(&cotmatrix(&x0, &tri2vtx)).unwrap())),
        ),
        (
            "one factorization: ring fixed (exaggerate's)",
            timed(|| drop(MinQuadWithFixed::precompute(&a, &ring).unwrap())),
        ),
        (
            "the same, solves by faer's supernodal factor (no copy into columns)",
            timed(|| drop(MinQuadWithFixed::precompute_with(&a, &ring, Cholesky::Supernodal).unwrap())),
        ),
        (
            "one factorization: ring + front handles fixed",
            timed(|| drop(MinQuadWithFixed::precompute(&a, &known_front).unwrap())),
        ),
        (
            "**`CaricRecon::new`** (L, LᵀL, 3 factorizations)",
            timed(|| {
                drop(CaricRecon::new(&topo, &fit.mesh.vtx2xyz, &fit.frame, &front_handles, &side_handles).unwrap())
            }),
        ),
        (
            "**`Session::new`** (`CaricRecon::new` + curves + 2 sketches)",
            Box::new(|| {
                let f = fit.clone();
                let t = Instant::now();
                drop(Session::new(topo.clone(), f, w, h, Infer::Naive, None).unwrap());
                ms(t)
            }),
        ),
        (
            "flattening: `Flattener::new` (UV raster, 64²)",
            timed(|| drop(Flattener::new(&topo))),
        ),
        (
            "flattening: L_d, L_m of M0",
            timed(|| drop(flattener.laplacian_maps(&fit.mesh.vtx2xyz, &fit.frame))),
        ),
    ];
    let results = time_round_robin(photo_rounds, &mut steps);
    print_table(&format!("Per photo, {photo_rounds} rounds"), &steps, &results);

    // --- per event --------------------------------------------------------------
    let apply = |k: usize| apply_step(&session, &cycle[k]);
    // The exaggeration's solve alone, through the factor's columns (as
    // caricRecon solves) and through faer's supernodes, interleaved.
    let ring_solves =
        [Cholesky::Columns, Cholesky::Supernodal].map(|c| MinQuadWithFixed::precompute_with(&a, &ring, c).unwrap());
    let ring_b: Vec<[f64; 3]> = x0.iter().map(|p| p.map(|c| 1e-3 * c)).collect();
    let ring_y: Vec<[f64; 3]> = ring.iter().map(|&v| x0[v]).collect();
    let mut steps: Vec<Step> = vec![
        (
            "the ring-fixed solve alone (3 columns), by the factor's columns",
            timed(|| drop(ring_solves[0].solve(&ring_b, &ring_y).unwrap())),
        ),
        (
            "the same by faer's supernodal solve",
            timed(|| drop(ring_solves[1].solve(&ring_b, &ring_y).unwrap())),
        ),
        (
            "flattening: S_d, S_m of the front sketch",
            timed(|| {
                drop(flattener.sketch_maps(
                    View::Front,
                    &sketch_points,
                    &fit.mesh.vtx2xyz,
                    &fit.frame,
                    &average.refined,
                ))
            }),
        ),
        (
            "flattening: λ map and back to vertices",
            timed(|| drop(flattener.sample(&flattener.flatten(&lambda32)))),
        ),
        (
            "**caricInfer: caricNet** (S maps + network + λ back to vertices)",
            timed(|| {
                face_net
                    .borrow_mut()
                    .infer(View::Front, &sketch_points, &mut net_lambda.borrow_mut())
                    .unwrap()
            }),
        ),
        (
            "caricRecon: `exaggerate` (λ bump on the nose)",
            timed(|| drop(recon.exaggerate(&lambda).unwrap())),
        ),
        (
            "caricRecon: `exaggerate_with`, the mouth's and both eyes' seams released",
            timed(|| drop(recon.exaggerate_with(&lambda, Released::ALL).unwrap())),
        ),
        (
            "caricRecon: `deform`, front view",
            timed(|| drop(recon.deform(&me, View::Front, &front_targets).unwrap())),
        ),
        (
            "caricRecon: `deform`, side view",
            timed(|| drop(recon.deform(&front, View::Side, &side_targets).unwrap())),
        ),
        (
            "**caricRecon per event** (exaggerate + front + side)",
            timed(|| {
                let me = recon.exaggerate(&lambda).unwrap();
                let front = recon.deform(&me, View::Front, &front_targets).unwrap();
                drop(recon.deform(&front, View::Side, &side_targets).unwrap());
            }),
        ),
        (
            "redraw: front + side curves of M_c, 2 × `Sketch::rebase`",
            timed(|| {
                rebase_front.rebase(&front_curves(level, &mc32)).unwrap();
                rebase_side.rebase(&side_curves(level, &side_view, &mc32)).unwrap();
            }),
        ),
        (
            "sketch: `Sketch::apply`, typical erase",
            Box::new(|| {
                let mut s = fresh_sketch.clone();
                let t = Instant::now();
                drop(s.apply(erase).unwrap());
                ms(t)
            }),
        ),
        (
            "sketch: `Sketch::apply`, typical draw",
            Box::new(|| {
                let mut s = erased_sketch.clone();
                let t = Instant::now();
                drop(s.apply(draw).unwrap());
                ms(t)
            }),
        ),
        (
            "sketch: `Sketch::apply`, a whole loop redrawn (obama_extreme's nose)",
            Box::new(|| {
                let mut s = loop_erased.clone();
                let t = Instant::now();
                drop(s.apply(&loop_draw).unwrap());
                ms(t)
            }),
        ),
        ("`Session::apply`: erase", apply(0)),
        ("**`Session::apply`: draw** (end to end)", apply(1)),
        ("`Session::apply`: undo (the draw)", apply(2)),
        ("`Session::apply`: undo (the erase)", apply(3)),
        (
            "replay `obama_widen_jaw.jsonl`, fresh session, per event",
            Box::new(|| {
                let mut s = Session::new(topo.clone(), fit.clone(), w, h, Infer::Naive, None).unwrap();
                let t = Instant::now();
                for e in &events {
                    s.apply(e).unwrap();
                }
                ms(t) / events.len() as f64
            }),
        ),
    ];
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!("Per event, {rounds} rounds ({} events in the replay)", events.len()),
        &steps,
        &results,
    );
    let t = draw_timings[0];
    println!(
        "`Session`'s own timings of one draw (a single sample): sketch {:.3} ms, caricInfer {:.4} ms, caricRecon {:.3} ms",
        t.sketch_ms, t.caric_infer_ms, t.caric_recon_ms
    );
}

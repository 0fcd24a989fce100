//! Benchmark of 3dWarping at 1080p: the per-photo precompute (visibility,
//! grid factorization) and the per-stroke warp (ARAP solve, resampling),
//! for several grid cells and smoothings (a smooth cell as large as the
//! cell is the piecewise-affine warp of the solved grid itself); medians
//! over interleaved rounds, printed as
//! Markdown tables for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench warping_3d [-- ROUNDS]` (default 40
//! rounds of each step, after 4 warm-up rounds).
//!
//! The mesh is the bundled skirted face topology (6,990 + 144 vertices) laid
//! out by its UVs over a 520×640 px face in the middle of a 1920×1080 photo,
//! a dome in depth; M_c bulges the middle of the face out by up to ~25 px.

use caric_imaging::{Border, Plane, warp_affine};
use caric_stages::FaceTopology;
use caric_stages::warping_3d::{WarpOptions, Warping3d, visible_front_facing};
use glam::Affine2;

mod common;
use common::{Step, print_table, time_round_robin, timed};

const W: usize = 1920;
const H: usize = 1080;

fn main() {
    let rounds = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(40);
    let topo = FaceTopology::bundled().unwrap();
    let tri2vtx = topo.skirted_tri2vtx();
    let anchors: Vec<usize> = (topo.refined.num_vertices()..topo.num_skirted_vertices()).collect();
    let m: Vec<[f32; 3]> = topo
        .skirted_vtx2uv()
        .iter()
        .map(|uv| {
            let (x, y) = (700.0 + 520.0 * uv[0], 220.0 + 640.0 * uv[1]);
            let r2 = ((x - 960.0) / 300.0).powi(2) + ((y - 540.0) / 360.0).powi(2);
            [x, y, -200.0 * (1.0 - r2).max(0.0).sqrt()]
        })
        .collect();
    let mc: Vec<[f32; 3]> = m
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - 960.0, p[1] - 540.0);
            let f = 0.25 * (-(dx * dx + dy * dy) / (2.0 * 120.0f32.powi(2))).exp();
            [p[0] + f * dx, p[1] + f * dy, p[2]]
        })
        .collect();
    let photo = Plane::from_vec(
        W,
        H,
        (0..W * H)
            .map(|i| {
                [
                    (i % W) as f32 % 256.0,
                    (i / W) as f32 % 256.0,
                    ((i % W + i / W) % 256) as f32,
                ]
            })
            .collect(),
    );

    let rgb = photo.to_rgb();

    let drivers = visible_front_facing(W, H, &m, &tri2vtx, WarpOptions::default().depth_tolerance);
    println!(
        "{}×{} photo, {} mesh vertices ({} visible and front-facing, {} anchors), {} triangles\n",
        W,
        H,
        m.len(),
        drivers.len(),
        anchors.len(),
        tri2vtx.len()
    );
    for (cell, smooth_cell) in [(10.0, 4.0), (16.0, 16.0), (16.0, 4.0), (16.0, 2.0), (20.0, 4.0)] {
        let options = WarpOptions {
            cell,
            smooth_cell,
            ..Default::default()
        };
        let warp = Warping3d::new(W, H, &m, &tri2vtx, &anchors, &options).unwrap();
        let grid = warp.deform(&mc).unwrap();
        let (nx, ny) = ((W as f32 / cell).ceil() as usize, (H as f32 / cell).ceil() as usize);
        let mut steps: Vec<Step> = vec![
            (
                "precompute: Warping3d::new (visibility + factorization)",
                timed(|| {
                    std::hint::black_box(Warping3d::new(W, H, &m, &tri2vtx, &anchors, &options).unwrap());
                }),
            ),
            (
                "per stroke: deform (ARAP solve, linear + 2 iterations)",
                timed(|| {
                    std::hint::black_box(warp.deform(&mc).unwrap());
                }),
            ),
            (
                "per stroke: resample at 1920×1080",
                timed(|| {
                    std::hint::black_box(grid.resample(&photo, W, H));
                }),
            ),
            (
                "per stroke: warp (deform + resample) = 3dWarping",
                timed(|| {
                    std::hint::black_box(warp.warp(&photo, &mc).unwrap());
                }),
            ),
            (
                "preview: deform for ½ scale + resample at 960×540",
                timed(|| {
                    std::hint::black_box(warp.deform_for(&mc, 0.5).unwrap().resample(&photo, W / 2, H / 2));
                }),
            ),
            // The same per-pixel work without a mesh, one thread: the
            // machine's load at the time, for comparing with cv2.remap.
            (
                "calibration: warp_affine (identity, 1 thread) at 1920×1080",
                timed(|| {
                    std::hint::black_box(warp_affine(&rgb, Affine2::IDENTITY, W, H, Border::Replicate));
                }),
            ),
        ];
        let results = time_round_robin(rounds, &mut steps);
        print_table(
            &format!(
                "cell {cell} px, smooth cell {smooth_cell} px: {nx}×{ny} cells, {} handles",
                warp.num_handles()
            ),
            &steps,
            &results,
        );
    }
}

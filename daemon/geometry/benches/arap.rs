//! Timings of the 2D ARAP grid warp at photo size:
//! `cargo bench -p caric-geometry --bench arap`.
//!
//! The grid of a 1920×1080 photo at 16 px cells (120×68 cells, 8,349
//! vertices), its border fixed, one handle at every point of a 40×50 lattice
//! over a face-sized ellipse (about 1,600 handles, as the face mesh's
//! visible vertices give), pushed out by a bulge of up to about 30 px;
//! prints a Markdown table of median (p10–p90) times.

use std::hint::black_box;

use caric_geometry::{Arap, ArapConstraint, grid_tri2vtx};
use caric_testkit::timing::row;

const W: f64 = 1920.0;
const H: f64 = 1080.0;
const CELL: f64 = 16.0;

fn main() {
    let (nx, ny) = ((W / CELL) as usize + 1, (H / CELL).ceil() as usize + 1);
    let (hx, hy) = (W / (nx - 1) as f64, H / (ny - 1) as f64);
    let vtx2xy: Vec<[f64; 2]> = (0..nx * ny)
        .map(|v| [(v % nx) as f64 * hx, (v / nx) as f64 * hy])
        .collect();
    let tri2vtx = grid_tri2vtx(nx, ny);
    let border: Vec<usize> = (0..nx * ny)
        .filter(|&v| v % nx == 0 || v % nx == nx - 1 || v / nx == 0 || v / nx == ny - 1)
        .collect();

    let centre = [960.0, 540.0];
    let points: Vec<[f64; 2]> = (0..40 * 50)
        .map(|k| {
            [
                centre[0] - 240.0 + 12.0 * (k % 40) as f64 + 0.37,
                centre[1] - 300.0 + 12.0 * (k / 40) as f64 + 0.61,
            ]
        })
        .filter(|p| ((p[0] - centre[0]) / 240.0).powi(2) + ((p[1] - centre[1]) / 300.0).powi(2) < 1.0)
        .collect();
    let constraints: Vec<ArapConstraint> = points
        .iter()
        .map(|p| {
            let (x, y) = (p[0] / hx, p[1] / hy);
            let (i, j) = (x as usize, y as usize);
            let (u, v) = (x - i as f64, y - j as f64);
            let cell = 2 * (j * (nx - 1) + i);
            let (tri, bary) = if u >= v {
                (cell, [1.0 - u, u - v, v])
            } else {
                (cell + 1, [1.0 - v, u, v - u])
            };
            ArapConstraint {
                tri,
                bary,
                weight: 10.0 * hx * hy,
            }
        })
        .collect();
    let targets: Vec<[f64; 2]> = points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let f = 0.25 * (-(dx * dx + dy * dy) / (2.0 * 120.0 * 120.0)).exp();
            [p[0] + f * dx, p[1] + f * dy]
        })
        .collect();

    let mut rows = vec![row(
        "precompute (assembly, symbolic + numeric LLᵀ, probe solve)",
        20,
        || {
            black_box(Arap::precompute(&vtx2xy, &tri2vtx, &constraints, &border).unwrap());
        },
    )];
    let arap = Arap::precompute(&vtx2xy, &tri2vtx, &constraints, &border).unwrap();
    for iterations in [0, 1, 2, 5] {
        rows.push(row(
            &format!("solve, linear + {iterations} local/global iterations"),
            100,
            || {
                black_box(arap.solve(&targets, iterations).unwrap());
            },
        ));
    }
    let energy: Vec<String> = [0, 1, 2, 5, 20]
        .iter()
        .map(|&it| {
            format!(
                "{it}: {:.4e}",
                arap.energy(&arap.solve(&targets, it).unwrap(), &targets).unwrap()
            )
        })
        .collect();

    println!(
        "{} vertices, {} triangles, {} fixed, {} handles\n",
        vtx2xy.len(),
        tri2vtx.len(),
        border.len(),
        constraints.len()
    );
    println!("| step | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
    for r in rows {
        println!("{r}");
    }
    println!("\nenergy after n iterations: {}", energy.join(", "));
}

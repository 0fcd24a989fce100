//! Timings of the Laplacian-editing solve at face-mesh size:
//! `cargo bench -p caric-geometry --bench min_quad_with_fixed`.
//!
//! An 84×84 bumpy, jittered grid (7,056 vertices), its boundary (332
//! vertices) known; prints a Markdown table of median (p10–p90) times.

use std::hint::black_box;
use std::time::Instant;

use caric_geometry::{Cholesky, MinQuadWithFixed, cotmatrix, laplacian_coordinates};
use caric_testkit::timing::{fmt_ms, row};
use faer::Par;
use faer::sparse::linalg::matmul::sparse_sparse_matmul;
use faer::sparse::{SparseColMat, Triplet};

const N: usize = 84;

fn main() {
    let (x0, tri2vtx) = mesh();
    let known: Vec<usize> = (0..x0.len()).filter(|&v| on_boundary(v)).collect();
    let y: Vec<[f64; 3]> = known.iter().map(|&v| x0[v]).collect();

    let l = cotmatrix(&x0, &tri2vtx);
    // L is symmetric, so LᵀL = L·L.
    let ltl = sparse_sparse_matmul(l.as_ref(), l.as_ref(), 1.0, Par::Seq).unwrap();
    let neg_l = {
        let t: Vec<_> = l.triplet_iter().map(|t| Triplet::new(t.row, t.col, -t.val)).collect();
        SparseColMat::try_new_from_triplets(l.nrows(), l.ncols(), &t).unwrap()
    };
    let delta = laplacian_coordinates(&l, &x0);
    let b_ltl: Vec<[f64; 3]> = laplacian_coordinates(&l, &delta)
        .iter()
        .map(|v| v.map(|x| -x))
        .collect();
    let b_zero = vec![[0.0; 3]; x0.len()];

    let mut rows = vec![
        row("cotmatrix assembly", 200, || {
            black_box(cotmatrix(&x0, &tri2vtx));
        }),
        row("LᵀL = L·L (sparse product)", 100, || {
            black_box(sparse_sparse_matmul(l.as_ref(), l.as_ref(), 1.0, Par::Seq).unwrap());
        }),
    ];
    const LAYOUTS: [Cholesky; 2] = [Cholesky::Columns, Cholesky::Supernodal];
    for (name, a, b) in [("A = LᵀL", &ltl, &b_ltl), ("A = −L", &neg_l, &b_zero)] {
        for layout in LAYOUTS {
            rows.push(row(
                &format!("{name}: precompute (split, symbolic + numeric LLᵀ, probe solve), solves by {layout:?}"),
                50,
                || {
                    black_box(MinQuadWithFixed::precompute_with(a, &known, layout).unwrap());
                },
            ));
        }
        // The two layouts' solves interleaved, so that both see the same
        // machine noise.
        let solvers = LAYOUTS.map(|layout| MinQuadWithFixed::precompute_with(a, &known, layout).unwrap());
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..300 {
            for (solver, t) in solvers.iter().zip(&mut times) {
                let start = Instant::now();
                black_box(solver.solve(b, &y).unwrap());
                t.push(start.elapsed());
            }
        }
        for (layout, mut t) in LAYOUTS.into_iter().zip(times) {
            t.sort_unstable();
            let [median, p10, p90] = [t.len() / 2, t.len() / 10, t.len() * 9 / 10].map(|k| fmt_ms(t[k], 3));
            rows.push(format!(
                "| {name}: solve, 3 right-hand sides, by {layout:?} (the two interleaved) | {} | {median} | {p10} | {p90} |",
                t.len()
            ));
        }
    }

    let x = MinQuadWithFixed::precompute(&ltl, &known)
        .unwrap()
        .solve(&b_ltl, &y)
        .unwrap();
    let err = x
        .iter()
        .zip(&x0)
        .flat_map(|(p, q)| (0..3).map(move |d| (p[d] - q[d]).abs()))
        .fold(0.0, f64::max);

    println!(
        "{} vertices, {} triangles, {} known; nnz(L) = {}, nnz(LᵀL) = {}\n",
        x0.len(),
        tri2vtx.len(),
        known.len(),
        l.compute_nnz(),
        ltl.compute_nnz()
    );
    println!("| step | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
    for r in rows.drain(..) {
        println!("{r}");
    }
    println!("\nλ = 1 check (A = LᵀL, b = −Lᵀ L x0): max |x − x0| = {err:.1e}");
    println!(
        "All rows use faer::Par::Seq; this build of faer has no rayon feature, so the \
         default parallelism is Par::Seq as well and there is nothing else to compare."
    );
}

fn on_boundary(v: usize) -> bool {
    let (i, j) = (v % N, v / N);
    i == 0 || j == 0 || i == N - 1 || j == N - 1
}

/// An `N×N` grid over `[0, 1]²` with its interior jittered and a smooth bump
/// in z, so that the cotangent weights are all different.
fn mesh() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let h = 1.0 / (N - 1) as f64;
    let vtx2xyz = (0..N * N)
        .map(|v| {
            let (i, j) = ((v % N) as f64, (v / N) as f64);
            let jitter = if on_boundary(v) {
                [0.0; 2]
            } else {
                [(v as f64 * 1.3).sin(), (v as f64 * 2.1).cos()]
            };
            let (x, y) = ((i + 0.2 * jitter[0]) * h, (j + 0.2 * jitter[1]) * h);
            [x, y, 0.3 * (-8.0 * ((x - 0.5).powi(2) + (y - 0.5).powi(2))).exp()]
        })
        .collect();
    (vtx2xyz, caric_geometry::grid_tri2vtx(N, N))
}

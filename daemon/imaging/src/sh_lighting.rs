//! Second-order spherical-harmonics (SH) lighting of a Lambertian surface,
//! and its estimation from a grey image whose normals are known (§6.1: a
//! simplified SIRFS with a reflectance-smoothness term and a lighting prior).
//!
//! Normals are unit vectors in the photo's frame: x right, y down, z into the
//! photo, so a surface facing the camera has n = (0, 0, −1). The shading of a
//! normal is `S(n) = Σ_k L_k Y_k(n)` over the nine real orthonormal SH basis
//! functions `Y_k` of [`sh_basis`]; `L` holds the coefficients of the
//! irradiance itself (the clamped-cosine convolution already applied, as in
//! Ramamoorthi & Hanrahan 2001), so a pixel is albedo · `S(n)`.

use std::f32::consts::PI;

use crate::Plane;

/// `1/(2√π)`, `√3/(2√π)`, `√15/(2√π)`, `√5/(4√π)`, `√15/(4√π)`: the
/// normalization constants of the real SH of degree 0, 1, 2 (m = ±1, ±2),
/// 2 (m = 0) and 2 (m = 2), orthonormal over the unit sphere.
const C0: f32 = 0.282_094_8;
const C1: f32 = 0.488_602_5;
const C2: f32 = 1.092_548_4;
const C3: f32 = 0.315_391_6;
const C4: f32 = 0.546_274_2;

/// The nine real SH basis functions at unit normal `n = (x, y, z)`, in the
/// order (l, m) = (0,0), (1,−1), (1,0), (1,1), (2,−2), (2,−1), (2,0), (2,1), (2,2):
/// `C0, C1·y, C1·z, C1·x, C2·xy, C2·yz, C3·(3z² − 1), C2·xz, C4·(x² − y²)`.
pub fn sh_basis(n: [f32; 3]) -> [f32; 9] {
    let [x, y, z] = n;
    [
        C0,
        C1 * y,
        C1 * z,
        C1 * x,
        C2 * x * y,
        C2 * y * z,
        C3 * (3.0 * z * z - 1.0),
        C2 * x * z,
        C4 * (x * x - y * y),
    ]
}

/// Global lighting: the nine SH coefficients of the irradiance, in the order
/// of [`sh_basis`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShLight(pub [f32; 9]);

impl ShLight {
    /// A uniform ambient shading `ambient` plus a distant light of
    /// `intensity` from unit direction `toward_light` (from the surface to the
    /// light): `S(n) ≈ ambient + intensity · max(0, n · toward_light)`, the
    /// clamped cosine's SH projection (band factors π, 2π/3, π/4).
    pub fn directional(toward_light: [f32; 3], intensity: f32, ambient: f32) -> Self {
        let band = [PI, 2.0 * PI / 3.0, PI / 4.0];
        let y = sh_basis(toward_light);
        let mut l: [f32; 9] = std::array::from_fn(|k| intensity * band[[0, 1, 1, 1, 2, 2, 2, 2, 2][k]] * y[k]);
        l[0] += ambient / C0;
        Self(l)
    }

    /// The prior of [`fit_sh_lighting`]: a typical frontal portrait lighting,
    /// ambient 0.3 and a light of 0.7 from above the camera
    /// (toward_light ∝ (0, −0.3, −1)), so the shading of a camera-facing
    /// normal is about 1.
    pub fn frontal() -> Self {
        let d: [f32; 3] = [0.0, -0.3, -1.0];
        let len = (d[1] * d[1] + d[2] * d[2]).sqrt();
        Self::directional(d.map(|c| c / len), 0.7, 0.3)
    }

    /// `S(n)` for a unit normal `n`; can be negative (the SH series is
    /// truncated) for normals facing away from all light.
    pub fn shading(&self, n: [f32; 3]) -> f32 {
        sh_basis(n).iter().zip(&self.0).map(|(y, l)| y * l).sum()
    }
}

/// Weights and stopping rule of [`fit_sh_lighting`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShFitParams {
    /// Spacing, in pixels of the fit's image, of the bilinear grid the albedo
    /// lives on: albedo varies smoothly over about this length. Raised where
    /// the region would need more than [`MAX_ALBEDO_NODES_PER_SIDE`] nodes.
    pub albedo_cell_px: f32,
    /// ρ: weight of the squared differences of neighbouring albedo nodes,
    /// relative to the mean number of samples a node carries.
    pub smoothness: f32,
    /// λ of the Gaussian prior towards [`ShFitParams::prior`].
    pub prior_weight: f32,
    pub prior: ShLight,
    pub max_iterations: usize,
    /// Stops when no coefficient of L moves by more than this times `L_0`.
    pub tolerance: f32,
}

impl Default for ShFitParams {
    fn default() -> Self {
        Self {
            albedo_cell_px: 12.0,
            smoothness: 0.05,
            prior_weight: 1e-4,
            prior: ShLight::frontal(),
            max_iterations: 30,
            tolerance: 1e-5,
        }
    }
}

/// The estimated lighting, and the albedo that goes with it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShFit {
    /// `L_0` equals the prior's.
    pub light: ShLight,
    /// Grey levels, `W×H` like the input; 0 outside the samples.
    pub albedo: Plane<f32>,
    /// Samples the fit used.
    pub samples: usize,
    /// Gauss–Newton steps taken.
    pub iterations: usize,
    /// √(mean (I − a·S)²) over the samples, grey levels.
    pub rms_residual: f32,
}

/// Why the lighting could not be estimated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ShFitError {
    #[error("{what} is {got:?} pixels, but the grey image is {expected:?}")]
    SizeMismatch {
        what: &'static str,
        got: (usize, usize),
        expected: (usize, usize),
    },
    #[error("{got} usable samples (region pixels with a unit normal), at least {min} needed")]
    TooFewSamples { got: usize, min: usize },
    #[error("the samples' normals spread by {spread_deg:.2}° (rms angle to their mean), at least {min_deg}° needed")]
    NormalsTooUniform { spread_deg: f32, min_deg: f32 },
    #[error("the grey value at ({x}, {y}) is not finite")]
    NonFiniteIntensity { x: usize, y: usize },
    #[error("the samples' mean grey value is {mean}: too dark to see any shading")]
    TooDark { mean: f32 },
}

/// Fewest samples: nine unknowns of L, with room for noise.
pub const MIN_SAMPLES: usize = 32;
/// Least rms angle of the normals to their mean, in degrees: below it the
/// directional terms are unobservable and the fit would return the prior.
pub const MIN_NORMAL_SPREAD_DEG: f32 = 3.0;
/// Most albedo grid nodes along the region's longer side (so at most this
/// squared in all), which bounds the solve's cost on a large region.
pub const MAX_ALBEDO_NODES_PER_SIDE: usize = 24;
/// Darkest usable mean grey value.
const MIN_MEAN_GREY: f32 = 1.0;

/// Estimates the lighting `L` of `grey` (`W×H`, 0–255) from the pixels of
/// `region` (`W×H`) with normals `normal` (`W×H`, unit; pixels whose normal is
/// not finite or shorter than 0.5 — no geometry — are left out, the rest
/// renormalized). The albedo is a bilinear function `a(p) = Σ_c B_c(p) a_c`
/// on a grid of spacing h ([`ShFitParams::albedo_cell_px`]) over the
/// region: the reflectance-smoothness assumption, built in. Minimizes over
/// L and the nodes `a_c`
///
/// `E = Σ_p (I_p − a(p) S_L(n_p))² + ρ (N/K) Σ_{c~c'} (a_c − a_c')² + λ N Ī² ‖L_{1..8} − L⁰_{1..8}‖²`
///
/// (N samples of mean grey Ī, K nodes, c ~ c' grid neighbours, L⁰ the prior,
/// so that ρ and λ are unitless). Scale: a·S is all the image sees, so `L_0`,
/// the mean shading over the sphere, is held at the prior's and the albedo
/// takes the image's units. E is bilinear in (a, L); it is minimized by
/// Gauss–Newton steps on both at once (backtracking so E never increases),
/// whose normal matrix is banded in the nodes with eight dense rows for L and
/// is factorized within that envelope. Alternating the two linear halves
/// instead crawls: the prior is all that separates a brighter albedo from
/// the z-terms of L on near-frontal normals.
pub fn fit_sh_lighting(
    grey: &Plane<f32>,
    normal: &Plane<[f32; 3]>,
    region: &Plane<bool>,
    params: &ShFitParams,
) -> Result<ShFit, ShFitError> {
    let expected = grey.size();
    if let Some((what, got)) = [("normal", normal.size()), ("region", region.size())]
        .into_iter()
        .find(|&(_, got)| got != expected)
    {
        return Err(ShFitError::SizeMismatch { what, got, expected });
    }
    let samples = Samples::new(grey, normal, region)?;
    let n = samples.pixel.len();
    let mean_grey = samples.grey.iter().map(|&g| f64::from(g)).sum::<f64>() / n as f64;
    if mean_grey < f64::from(MIN_MEAN_GREY) {
        return Err(ShFitError::TooDark { mean: mean_grey as f32 });
    }
    let grid = AlbedoGrid::new(&samples.pixel, grey.width, params.albedo_cell_px);
    let k = grid.nodes;
    let weights = Weights {
        smooth: f64::from(params.smoothness) * n as f64 / k as f64,
        prior: f64::from(params.prior_weight) * n as f64 * mean_grey * mean_grey,
    };

    // θ = (a_1..K, L_1..8).
    let l0 = f64::from(params.prior.0[0]);
    let prior: [f64; 8] = std::array::from_fn(|j| f64::from(params.prior.0[j + 1]));
    let mean_shading = samples
        .basis
        .iter()
        .map(|y| dot9(y, &params.prior.0) as f64)
        .sum::<f64>()
        / n as f64;
    let mut theta = vec![mean_grey / mean_shading.max(1e-3); k];
    theta.extend(prior);
    let mut energy = samples.energy(&grid, &theta, l0, &prior, &weights);
    let mut iterations = 0;
    while iterations < params.max_iterations {
        iterations += 1;
        let step = samples.gauss_newton_step(&grid, &theta, l0, &prior, &weights);
        let mut t = 1.0;
        let accepted = loop {
            let trial: Vec<f64> = theta.iter().zip(&step).map(|(x, d)| x + t * d).collect();
            let e = samples.energy(&grid, &trial, l0, &prior, &weights);
            if e <= energy {
                theta = trial;
                energy = e;
                break true;
            }
            t *= 0.5;
            if t < 1e-3 {
                break false;
            }
        };
        let moved = step[k..].iter().map(|d| (t * d).abs()).fold(0.0, f64::max);
        if !accepted || moved <= f64::from(params.tolerance) * l0.abs() {
            break;
        }
    }

    let light = ShLight(std::array::from_fn(|j| {
        if j == 0 { l0 as f32 } else { theta[k + j - 1] as f32 }
    }));
    let mut albedo = Plane::filled(grey.width, grey.height, 0.0);
    for (i, &p) in samples.pixel.iter().enumerate() {
        albedo.data[p] = grid.albedo(i, &theta) as f32;
    }
    let data_sq: f64 = (0..n)
        .map(|i| {
            (f64::from(samples.grey[i]) - grid.albedo(i, &theta) * f64::from(dot9(&samples.basis[i], &light.0))).powi(2)
        })
        .sum();
    Ok(ShFit {
        light,
        albedo,
        samples: n,
        iterations,
        rms_residual: (data_sq / n as f64).sqrt() as f32,
    })
}

fn dot9(a: &[f32; 9], b: &[f32; 9]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The weights of the energy's two regularizers, in its units.
struct Weights {
    smooth: f64,
    prior: f64,
}

/// The fit's samples: `#N` pixels with their grey value and SH basis.
struct Samples {
    /// Pixel index of each sample, `#N`.
    pixel: Vec<usize>,
    grey: Vec<f32>,
    /// `#N×9`.
    basis: Vec<[f32; 9]>,
}

impl Samples {
    fn new(grey: &Plane<f32>, normal: &Plane<[f32; 3]>, region: &Plane<bool>) -> Result<Self, ShFitError> {
        let w = grey.width;
        let (mut pixel, mut grey_s, mut unit) = (Vec::new(), Vec::new(), Vec::new());
        for p in 0..grey.data.len() {
            let n = normal.data[p];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if !region.data[p] || !len.is_finite() || len < 0.5 {
                continue;
            }
            let g = grey.data[p];
            if !g.is_finite() {
                return Err(ShFitError::NonFiniteIntensity { x: p % w, y: p / w });
            }
            pixel.push(p);
            grey_s.push(g);
            unit.push(n.map(|c| c / len));
        }
        if pixel.len() < MIN_SAMPLES {
            return Err(ShFitError::TooFewSamples {
                got: pixel.len(),
                min: MIN_SAMPLES,
            });
        }
        let mean = unit
            .iter()
            .fold([0.0f64; 3], |m, n| std::array::from_fn(|d| m[d] + f64::from(n[d])));
        let len = (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2])
            .sqrt()
            .max(1e-12);
        // Mean of sin² of the angle to the mean normal.
        let sin2 = unit
            .iter()
            .map(|n| 1.0 - ((0..3).map(|d| f64::from(n[d]) * mean[d]).sum::<f64>() / len).powi(2))
            .sum::<f64>()
            / unit.len() as f64;
        let spread_deg = sin2.max(0.0).sqrt().asin().to_degrees() as f32;
        if spread_deg < MIN_NORMAL_SPREAD_DEG {
            return Err(ShFitError::NormalsTooUniform {
                spread_deg,
                min_deg: MIN_NORMAL_SPREAD_DEG,
            });
        }
        Ok(Self {
            pixel,
            grey: grey_s,
            basis: unit.into_iter().map(sh_basis).collect(),
        })
    }

    /// `E(θ)` of [`fit_sh_lighting`].
    fn energy(&self, grid: &AlbedoGrid, theta: &[f64], l0: f64, prior: &[f64; 8], w: &Weights) -> f64 {
        let k = grid.nodes;
        let data: f64 = (0..self.pixel.len())
            .map(|i| {
                (f64::from(self.grey[i]) - grid.albedo(i, theta) * shading(&self.basis[i], l0, &theta[k..])).powi(2)
            })
            .sum();
        let smooth: f64 = grid.edges.iter().map(|&(a, b)| (theta[a] - theta[b]).powi(2)).sum();
        let prior: f64 = theta[k..].iter().zip(prior).map(|(x, p)| (x - p).powi(2)).sum();
        data + w.smooth * smooth + w.prior * prior
    }

    /// The Gauss–Newton step `δθ = −(JᵀJ + R)⁻¹ (Jᵀr + R-gradient)`.
    fn gauss_newton_step(&self, grid: &AlbedoGrid, theta: &[f64], l0: f64, prior: &[f64; 8], w: &Weights) -> Vec<f64> {
        let k = grid.nodes;
        let dim = k + 8;
        let mut h = vec![0.0; dim * dim];
        let mut g = vec![0.0; dim];
        // J's rows have 12 non-zeros: 4 nodes, then L_1..8, whose 8×8 block
        // and gradient are summed apart.
        let mut h_ll = [[0.0f64; 8]; 8];
        let mut g_l = [0.0f64; 8];
        for i in 0..self.pixel.len() {
            let y = &self.basis[i];
            let s = shading(y, l0, &theta[k..]);
            let a = grid.albedo(i, theta);
            let r = a * s - f64::from(self.grey[i]);
            let (nodes, bw) = &grid.sample2node[i];
            let j_node: [f64; 4] = std::array::from_fn(|c| f64::from(bw[c]) * s);
            let j_l: [f64; 8] = std::array::from_fn(|j| a * f64::from(y[j + 1]));
            for u in 0..8 {
                g_l[u] += j_l[u] * r;
                for v in 0..=u {
                    h_ll[u][v] += j_l[u] * j_l[v];
                }
                let row = &mut h[(k + u) * dim..];
                for c in 0..4 {
                    row[nodes[c]] += j_l[u] * j_node[c];
                }
            }
            for c in 0..4 {
                g[nodes[c]] += j_node[c] * r;
                for d in 0..4 {
                    // The lower triangle only.
                    if nodes[d] <= nodes[c] {
                        h[nodes[c] * dim + nodes[d]] += j_node[c] * j_node[d];
                    }
                }
            }
        }
        for u in 0..8 {
            g[k + u] += g_l[u];
            for v in 0..=u {
                h[(k + u) * dim + k + v] += h_ll[u][v];
            }
        }
        for &(a, b) in &grid.edges {
            let (hi, lo) = (a.max(b), a.min(b));
            h[a * dim + a] += w.smooth;
            h[b * dim + b] += w.smooth;
            h[hi * dim + lo] -= w.smooth;
            g[a] += w.smooth * (theta[a] - theta[b]);
            g[b] += w.smooth * (theta[b] - theta[a]);
        }
        for j in 0..8 {
            h[(k + j) * dim + k + j] += w.prior;
            g[k + j] += w.prior * (theta[k + j] - prior[j]);
        }
        // A ridge, 1e-9 of the mean diagonal: nodes a sample barely touches.
        let ridge = 1e-9 * (0..dim).map(|i| h[i * dim + i]).sum::<f64>() / dim as f64;
        for i in 0..dim {
            h[i * dim + i] += ridge;
        }
        let mut first: Vec<usize> = grid.first.clone();
        first.extend([0; 8]);
        envelope_cholesky_solve(&mut h, dim, &first, &mut g);
        g.iter().map(|x| -x).collect()
    }
}

/// `S(n)` from the basis `y` with `L_0 = l0` and `L_{1..8} = rest`.
fn shading(y: &[f32; 9], l0: f64, rest: &[f64]) -> f64 {
    l0 * f64::from(y[0]) + rest.iter().zip(&y[1..]).map(|(l, y)| l * f64::from(*y)).sum::<f64>()
}

/// The albedo's bilinear grid: the nodes some sample touches, compacted.
struct AlbedoGrid {
    /// K.
    nodes: usize,
    /// `#N`: each sample's 4 node indices and bilinear weights.
    sample2node: Vec<([usize; 4], [f32; 4])>,
    /// Grid-neighbour pairs of nodes.
    edges: Vec<(usize, usize)>,
    /// `#K`: the lowest node index a node's row of the normal matrix can hold
    /// (its 3×3 grid neighbourhood), the envelope of the factorization.
    first: Vec<usize>,
}

impl AlbedoGrid {
    /// Nodes at `(x0 + i h, y0 + j h)` over the bounding box of `pixel`
    /// (indices into an image `width` wide).
    fn new(pixel: &[usize], width: usize, cell_px: f32) -> Self {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &p in pixel {
            let (x, y) = (p % width, p / width);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
        }
        let side = (x1 - x0).max(y1 - y0) as f32;
        let h = cell_px.max(side / (MAX_ALBEDO_NODES_PER_SIDE - 1) as f32).max(1.0);
        let nx = (((x1 - x0) as f32 / h).ceil() as usize).max(1) + 1;
        let ny = (((y1 - y0) as f32 / h).ceil() as usize).max(1) + 1;
        let cell = |c: f32, n: usize| {
            let i = (c.floor().max(0.0) as usize).min(n - 2);
            (i, c - i as f32)
        };
        let raw: Vec<([usize; 4], [f32; 4])> = pixel
            .iter()
            .map(|&p| {
                let (i, fx) = cell(((p % width - x0) as f32 + 0.5) / h, nx);
                let (j, fy) = cell(((p / width - y0) as f32 + 0.5) / h, ny);
                let n = j * nx + i;
                (
                    [n, n + 1, n + nx, n + nx + 1],
                    [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy],
                )
            })
            .collect();
        let mut compact = vec![usize::MAX; nx * ny];
        for (n, _) in &raw {
            for &v in n {
                compact[v] = 0;
            }
        }
        let mut nodes = 0;
        for c in compact.iter_mut().filter(|c| **c == 0) {
            *c = nodes;
            nodes += 1;
        }
        let sample2node = raw.into_iter().map(|(n, w)| (n.map(|v| compact[v]), w)).collect();
        let mut edges = Vec::new();
        let mut first = vec![0; nodes];
        for node in 0..nx * ny {
            let c = compact[node];
            if c == usize::MAX {
                continue;
            }
            let (i, j) = (node % nx, node / nx);
            if i + 1 < nx && compact[node + 1] != usize::MAX {
                edges.push((c, compact[node + 1]));
            }
            if j + 1 < ny && compact[node + nx] != usize::MAX {
                edges.push((c, compact[node + nx]));
            }
            first[c] = (j.saturating_sub(1)..=j)
                .flat_map(|jj| (i.saturating_sub(1)..(i + 2).min(nx)).map(move |ii| jj * nx + ii))
                .map(|v| compact[v])
                .min()
                .unwrap_or(c)
                .min(c);
        }
        Self {
            nodes,
            sample2node,
            edges,
            first,
        }
    }

    /// `a(p)` of sample `i` for nodes `theta[..K]`.
    fn albedo(&self, i: usize, theta: &[f64]) -> f64 {
        let (n, w) = &self.sample2node[i];
        (0..4).map(|c| f64::from(w[c]) * theta[n[c]]).sum()
    }
}

/// Solves `A x = b` in place (`b` becomes x) for symmetric positive definite
/// `A: n×n` (row-major, lower triangle read) whose row i is zero left of
/// column `first[i]`; Cholesky fill stays inside that envelope.
fn envelope_cholesky_solve(a: &mut [f64], n: usize, first: &[usize], b: &mut [f64]) {
    for i in 0..n {
        for j in first[i]..=i {
            let lo = first[i].max(first[j]);
            let dot: f64 = (lo..j).map(|k| a[i * n + k] * a[j * n + k]).sum();
            let v = a[i * n + j] - dot;
            a[i * n + j] = if i == j {
                v.max(f64::MIN_POSITIVE).sqrt()
            } else {
                v / a[j * n + j]
            };
        }
    }
    for i in 0..n {
        let dot: f64 = (first[i]..i).map(|k| a[i * n + k] * b[k]).sum();
        b[i] = (b[i] - dot) / a[i * n + i];
    }
    for i in (0..n).rev() {
        b[i] /= a[i * n + i];
        for k in first[i]..i {
            b[k] -= a[i * n + k] * b[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_testkit::noise::gaussian_f32;

    fn normalize(v: [f32; 3]) -> [f32; 3] {
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / len)
    }

    /// Normals `W×W` of the depth map `depth(x, y)` (z into the photo),
    /// camera-facing: n ∝ (∂z/∂x, ∂z/∂y, −1); zero where `depth` is None.
    fn normals_of(w: usize, depth: impl Fn(f32, f32) -> Option<f32>) -> Plane<[f32; 3]> {
        let h = 0.25;
        Plane::from_vec(
            w,
            w,
            (0..w * w)
                .map(|p| {
                    let (x, y) = ((p % w) as f32 + 0.5, (p / w) as f32 + 0.5);
                    match (depth(x - h, y), depth(x + h, y), depth(x, y - h), depth(x, y + h)) {
                        (Some(l), Some(r), Some(u), Some(d)) => {
                            normalize([(r - l) / (2.0 * h), (d - u) / (2.0 * h), -1.0])
                        }
                        _ => [0.0; 3],
                    }
                })
                .collect(),
        )
    }

    fn sphere(w: usize) -> Plane<[f32; 3]> {
        let r = 0.45 * w as f32;
        let c = 0.5 * w as f32;
        normals_of(w, |x, y| {
            let d2 = r * r - (x - c).powi(2) - (y - c).powi(2);
            // The rim's normals are too steep to difference; leave it out.
            (d2 > (0.2 * r).powi(2)).then(|| -d2.sqrt())
        })
    }

    /// A face-like relief: an ellipsoidal head with a nose ridge, cheekbones
    /// and eye sockets, normals within about 50° of the view direction.
    fn face(w: usize) -> Plane<[f32; 3]> {
        let s = w as f32;
        let g = |x: f32, y: f32, cx: f32, cy: f32, sx: f32, sy: f32| {
            (-((x - cx) / sx).powi(2) - ((y - cy) / sy).powi(2)).exp()
        };
        normals_of(w, |x, y| {
            let (u, v) = (x / s - 0.5, y / s - 0.5);
            let e = 1.0 - (u / 0.45).powi(2) - (v / 0.5).powi(2);
            (e > 0.15).then(|| {
                let head = -0.35 * s * e.sqrt();
                let nose = -0.12 * s * g(u, v, 0.0, 0.05, 0.05, 0.16);
                let cheeks = -0.04 * s * (g(u, v, -0.2, 0.1, 0.1, 0.1) + g(u, v, 0.2, 0.1, 0.1, 0.1));
                let eyes = 0.04 * s * (g(u, v, -0.15, -0.1, 0.07, 0.05) + g(u, v, 0.15, -0.1, 0.07, 0.05));
                head + nose + cheeks + eyes
            })
        })
    }

    fn side_light() -> ShLight {
        ShLight::directional(normalize([-0.6, -0.3, -0.74]), 0.8, 0.25)
    }

    /// The image `albedo(x, y) · S(n) + noise` and the region where `n` exists.
    fn render(
        normal: &Plane<[f32; 3]>,
        light: &ShLight,
        albedo: impl Fn(f32, f32) -> f32,
        noise: f32,
    ) -> (Plane<f32>, Plane<bool>) {
        let mut gauss = gaussian_f32(0x9e37_79b9_7f4a_7c15);
        let w = normal.width;
        let grey = (0..normal.data.len())
            .map(|p| {
                let (x, y) = ((p % w) as f32, (p / w) as f32);
                albedo(x, y) * light.shading(normal.data[p]) + noise * gauss()
            })
            .collect();
        (Plane::from_vec(w, normal.height, grey), normal.map(|n| n[2] < 0.0))
    }

    fn cosine(a: &ShLight, b: &ShLight) -> f32 {
        dot9(&a.0, &b.0) / (dot9(&a.0, &a.0) * dot9(&b.0, &b.0)).sqrt()
    }

    /// The worst relative error of the fitted shading ratio S(n)/S(n_ref)
    /// over the region's normals, n_ref the camera-facing normal.
    fn worst_ratio_error(fit: &ShLight, truth: &ShLight, normal: &Plane<[f32; 3]>, region: &Plane<bool>) -> f32 {
        let reference = [0.0, 0.0, -1.0];
        normal
            .data
            .iter()
            .zip(&region.data)
            .filter(|(_, r)| **r)
            .map(|(&n, _)| {
                let want = truth.shading(n) / truth.shading(reference);
                let got = fit.shading(n) / fit.shading(reference);
                (got / want - 1.0).abs()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn the_basis_is_orthonormal_over_the_sphere() {
        // A Fibonacci lattice: near-uniform points, equal weights 4π/M.
        let m = 20_000;
        let mut gram = [[0.0f64; 9]; 9];
        for i in 0..m {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / m as f64;
            let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            let r = (1.0 - z * z).sqrt();
            let y = sh_basis([(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32]);
            for j in 0..9 {
                for k in 0..9 {
                    gram[j][k] += f64::from(y[j]) * f64::from(y[k]) * 4.0 * std::f64::consts::PI / m as f64;
                }
            }
        }
        for (j, row) in gram.iter().enumerate() {
            for (k, &g) in row.iter().enumerate() {
                let want = if j == k { 1.0 } else { 0.0 };
                assert!((g - want).abs() < 1e-3, "⟨Y{j}, Y{k}⟩ = {g}");
            }
        }
    }

    #[test]
    fn a_directional_light_approximates_the_clamped_cosine() {
        let d = normalize([0.3, -0.4, -0.8]);
        let light = ShLight::directional(d, 1.0, 0.2);
        let mut worst = 0.0f32;
        for i in 0..2000 {
            let z = 1.0 - (2.0 * i as f32 + 1.0) / 2000.0;
            let phi = i as f32 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let n = [r * phi.cos(), r * phi.sin(), z];
            let cos = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            worst = worst.max((light.shading(n) - 0.2 - cos.max(0.0)).abs());
        }
        // The order-2 series is known to be within about 0.1 of the clamped cosine.
        assert!(worst < 0.11, "worst error {worst}");
        assert!((ShLight::frontal().shading([0.0, 0.0, -1.0]) - 1.0).abs() < 0.01);
    }

    #[test]
    fn a_sphere_of_constant_albedo_gives_back_its_lighting() {
        let normal = sphere(96);
        let truth = side_light();
        let (grey, region) = render(&normal, &truth, |_, _| 170.0, 0.0);
        let fit = fit_sh_lighting(&grey, &normal, &region, &ShFitParams::default()).unwrap();
        assert!(cosine(&fit.light, &truth) > 0.995, "{:?} vs {truth:?}", fit.light);
        assert!(worst_ratio_error(&fit.light, &truth, &normal, &region) < 0.02);
        assert_eq!(fit.light.0[0], ShLight::frontal().0[0], "the scale is fixed by L_0");
        assert!(fit.rms_residual < 0.5, "rms residual {}", fit.rms_residual);
        // Far from the prior it started at.
        assert!(cosine(&ShLight::frontal(), &truth) < 0.97);
    }

    #[test]
    fn a_face_with_smoothly_varying_albedo_gives_back_its_lighting() {
        let normal = face(128);
        let truth = side_light();
        // Albedo varies by ±15 % across the face, slowly.
        let (grey, region) = render(
            &normal,
            &truth,
            |x, y| 160.0 * (1.0 + 0.15 * ((x + 0.5 * y) / 60.0).sin()),
            0.0,
        );
        let fit = fit_sh_lighting(&grey, &normal, &region, &ShFitParams::default()).unwrap();
        let err = worst_ratio_error(&fit.light, &truth, &normal, &region);
        assert!(cosine(&fit.light, &truth) > 0.99, "{:?} vs {truth:?}", fit.light);
        assert!(err < 0.05, "worst ratio error {err}");
        let prior_err = worst_ratio_error(&ShLight::frontal(), &truth, &normal, &region);
        assert!(prior_err > 5.0 * err, "the prior alone: {prior_err}");
    }

    #[test]
    fn noise_degrades_the_fit_gracefully() {
        let normal = face(128);
        let truth = side_light();
        let mut last = 0.0;
        for noise in [0.0, 4.0, 12.0] {
            let (grey, region) = render(&normal, &truth, |_, _| 160.0, noise);
            let fit = fit_sh_lighting(&grey, &normal, &region, &ShFitParams::default()).unwrap();
            let err = worst_ratio_error(&fit.light, &truth, &normal, &region);
            assert!(cosine(&fit.light, &truth) > 0.98, "noise {noise}: {:?}", fit.light);
            assert!(err < 0.02 + 0.01 * noise, "noise {noise}: worst ratio error {err}");
            assert!(
                (fit.rms_residual - noise).abs() < 0.1 * noise + 0.5,
                "noise {noise}: rms {}",
                fit.rms_residual
            );
            last = err;
        }
        assert!(last > 0.0);
    }

    #[test]
    fn degenerate_inputs_are_typed_errors() {
        let normal = sphere(32);
        let (grey, region) = render(&normal, &side_light(), |_, _| 150.0, 0.0);
        let p = ShFitParams::default();

        let few = Plane::from_vec(32, 32, (0..32 * 32).map(|p| region.data[p] && p % 32 == 16).collect());
        assert!(matches!(
            fit_sh_lighting(&grey, &normal, &few, &p),
            Err(ShFitError::TooFewSamples { .. })
        ));

        let flat = normal.map(|_| [0.0, 0.0, -1.0]);
        assert!(matches!(
            fit_sh_lighting(&grey, &flat, &region, &p),
            Err(ShFitError::NormalsTooUniform { .. })
        ));

        let dark = grey.map(|_| 0.0);
        assert!(matches!(
            fit_sh_lighting(&dark, &normal, &region, &p),
            Err(ShFitError::TooDark { .. })
        ));

        let mut nan = grey.clone();
        let inside = region.data.iter().position(|&r| r).unwrap();
        nan.data[inside] = f32::NAN;
        assert_eq!(
            fit_sh_lighting(&nan, &normal, &region, &p),
            Err(ShFitError::NonFiniteIntensity {
                x: inside % 32,
                y: inside / 32
            })
        );

        let small = Plane::filled(31, 32, true);
        assert_eq!(
            fit_sh_lighting(&grey, &normal, &small, &p),
            Err(ShFitError::SizeMismatch {
                what: "region",
                got: (31, 32),
                expected: (32, 32)
            })
        );
    }
}

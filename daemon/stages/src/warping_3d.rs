//! 3dWarping (§6.1, "Warping"): the photo warped as rigidly as possible by a
//! regular triangulation of its frame, driven by the projected displacements
//! of M's visible, front-facing vertices from M to M_c, giving I^b_c; and
//! the paper's "2D-Warping" baseline, the same grid driven by sketch curve
//! points alone.
//!
//! The warp is smooth: the solved grid's displacement is resampled by its
//! cubic B-spline onto cells of about 4 px ([`WarpOptions::smooth_cell`];
//! larger for a large face), so that a strong edge crossing the grid (a
//! jaw's outline, an ear's rim) bends gradually instead of stepping at
//! every cell edge, as a piecewise-affine warp of the solved cells makes it.
//!
//! The warp never folds: after the solve, [`BoundedDistortion`] relaxes the
//! displacement wherever a cell would invert, collapse below a fifth of its
//! area or stretch so that neighbouring pixels' displacements differ by more
//! than a pixel ([`WarpOptions::limits`]). Where the face grows over its
//! surroundings, the background is bent out of the way no further than that,
//! and the depth-buffered face render covers the rest through the fusion.
//! The anchor ring (which caricRecon holds still) drives the warp with the
//! displacement of the silhouette vertex it extends (where that is hidden,
//! of the nearest visible face vertex), and the seen silhouette drives it
//! too, so the photo's outline goes where M_c's is, the background beside
//! the face follows it, and the displacement dies out smoothly towards the
//! region's fixed border, instead of tearing between the moved silhouette
//! and a ring pinned just outside it. The grid has at least
//! [`WarpOptions::cells_per_face`] cells across the face, so that a small
//! face's warp can follow its edit, and at most
//! [`WarpOptions::max_cells_per_face`], so that a large one's costs what
//! the face's size asks, not the photo's.
//!
//! Per photo, the driving points are where M's vertices lie, so the grid's
//! system (rigidity + handles at those points, border fixed) is factored once
//! ([`GridWarp::new`]); each stroke only changes the targets (M_c), which
//! costs a few triangular solves plus the resampling. For 3dWarping the grid
//! spans the face's surroundings (the face's box grown by its size on every
//! side), not the whole photo: the displacement has died out by then, and
//! both the solve and the resampling cost what the face's size asks.

use caric_geometry::{
    Arap, ArapConstraint, ArapError, BoundedDistortion, DistortionLimits, DistortionReport, grid_spline, grid_tri2vtx,
    per_vertex_normals,
};
use caric_imaging::rasterize::{UNCOVERED, rasterize};
use caric_imaging::{Border, Plane, Rect, sample_bicubic, sample_bilinear};
use glam::{DMat2, DVec2, Vec2};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// How the grid is laid out and how hard the handles pull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarpOptions {
    /// Largest cell side, px (but for a large face in 3dWarping, see
    /// `max_cells_per_face`). 16 at 1080p: 120×68 cells over the frame, 8,349
    /// unknowns, whose solves cost far less than the resampling; finer grids
    /// buy little, since the face mesh's vertices are themselves about this
    /// far apart at 1080p.
    pub cell: f32,
    /// For 3dWarping, at least this many cells across the face's longer
    /// side: the grid follows only displacements that vary over several
    /// cells, so a small face gets a finer grid (the astronaut's 150 px
    /// mesh, 6 px cells; a 1080p portrait's face keeps 16 px).
    pub cells_per_face: f32,
    /// For 3dWarping, at most this many cells across the face's longer
    /// side: the cells of a face over 640 px grow with it (a 6 MP
    /// portrait's 1,500 px: 38 px cells), and the smoothed cells by the same
    /// factor; the resampling stays at full resolution. This is the warp's
    /// working resolution: on 40 cells across, M_c's visible vertices are
    /// followed within a few pixels of what 16 px cells give (`tests/
    /// synthesis.rs`, the large photo), at a tenth of the solve and a third
    /// of the resampling.
    pub max_cells_per_face: f32,
    /// Each handle's weight in units of a cell's area: at 10 the face
    /// follows M_c closely and the rigidity decides only between handles.
    pub weight: f64,
    /// Local/global iterations after the linear (R = I) solve.
    pub iterations: usize,
    /// How far behind the depth buffer (as a fraction of the mesh's width) a
    /// vertex may lie and still count as visible: the z-buffer is sampled at
    /// pixel centres, not at the vertex.
    pub depth_tolerance: f32,
    /// What the warp may do to each cell: the Jacobian determinant at least
    /// 0.2, neighbouring pixels' displacements at most 1 px apart.
    pub limits: DistortionLimits,
    /// The solved grid's displacement is resampled, by its cubic B-spline
    /// ([`grid_spline`]), onto cells of at most this side, px: a
    /// piecewise-affine warp on the solved cells bends a strong edge (a
    /// jaw's outline with its rim light) into visible steps at their edges.
    pub smooth_cell: f32,
}

impl Default for WarpOptions {
    fn default() -> Self {
        Self {
            cell: 16.0,
            cells_per_face: 24.0,
            max_cells_per_face: 40.0,
            weight: 10.0,
            iterations: 2,
            depth_tolerance: 0.01,
            limits: DistortionLimits {
                min_det: 0.2,
                max_jump: 1.0,
            },
            smooth_cell: 4.0,
        }
    }
}

/// Why a warp could not be set up or computed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WarpError {
    #[error("the photo is {width}×{height}; a warp needs at least one pixel")]
    EmptyPhoto { width: usize, height: usize },
    #[error("the grid cell must be a positive number of pixels, not {0}")]
    BadCell(f32),
    #[error("the smoothed grid's cell must be a positive number of pixels, not {0}")]
    BadSmoothCell(f32),
    #[error("the grid's region {region:?} is empty or leaves the {width}×{height} frame")]
    BadRegion { region: Rect, width: usize, height: usize },
    #[error("the face lies wholly outside the photo")]
    FaceOutside,
    #[error("{what} has {got} rows, but {expected} are needed")]
    Length {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("triangle {tri} refers to vertex {vtx}, out of range for {n} vertices")]
    VertexOutOfRange { tri: usize, vtx: usize, n: usize },
    #[error("anchor {k} is vertex {vtx}, out of range for {n} vertices")]
    AnchorOutOfRange { k: usize, vtx: usize, n: usize },
    #[error(transparent)]
    Arap(#[from] ArapError),
}

/// The regular triangulation of a region of a `width × height` photo's
/// frame, factored for handles at fixed points: the precomputation of one
/// photo.
#[derive(Debug)]
pub struct GridWarp {
    width: usize,
    height: usize,
    region: Rect,
    /// `#V×2` the solved grid's positions, px of the frame, row by row,
    /// `columns` wide.
    rest: Vec<[f64; 2]>,
    columns: usize,
    /// The solved grid's cell, px.
    cell: [f64; 2],
    /// [`WarpOptions::smooth_cell`].
    smooth_cell: f32,
    /// The smooth grids' layouts made so far, by subdivision (one for the
    /// photo's size, one for each preview size in use).
    fine: Mutex<Vec<Arc<FineGrid>>>,
    arap: Arap,
    /// For each handle, the index of its point among those given to `new`
    /// (points outside the photo are dropped).
    handle2point: Vec<usize>,
    num_points: usize,
    iterations: usize,
    /// Keeps each deformation within the options' limits, the border fixed.
    bound: BoundedDistortion,
}

/// A smooth grid's layout: every solved cell split `subdivision ×
/// subdivision`; shared by every deformation of one [`GridWarp`] at it.
#[derive(Debug)]
struct FineGrid {
    subdivision: usize,
    columns: usize,
    rest: Arc<[[f32; 2]]>,
    tri2vtx: Arc<[[usize; 3]]>,
}

impl FineGrid {
    /// The regular `nx × ny` grid over `region` with each cell split `k × k`.
    fn new(region: Rect, nx: usize, ny: usize, k: usize) -> Self {
        let (fx, fy) = ((nx - 1) * k + 1, (ny - 1) * k + 1);
        let hx = region.width() as f64 / (fx - 1) as f64;
        let hy = region.height() as f64 / (fy - 1) as f64;
        let (ox, oy) = (region.x0 as f64, region.y0 as f64);
        Self {
            subdivision: k,
            columns: fx,
            rest: (0..fx * fy)
                .map(|v| [(ox + (v % fx) as f64 * hx) as f32, (oy + (v / fx) as f64 * hy) as f32])
                .collect(),
            tri2vtx: grid_tri2vtx(fx, fy).into(),
        }
    }
}

/// The warp as solved, before its smoothing: the displacement of a regular
/// grid's vertices over `region` of the `width × height` frame. Vertex
/// `(i, j)` (`i < columns`, `j < rows`) rests at `(x0 + i·w/(columns − 1),
/// y0 + j·h/(rows − 1))` for the region's `w × h`; the warp is the field's
/// uniform cubic B-spline ([`grid_spline`]: zero along the border), what a
/// client holding the photo needs to draw the warp itself.
#[derive(Debug, Clone, PartialEq)]
pub struct WarpField {
    pub width: usize,
    pub height: usize,
    pub region: Rect,
    pub columns: usize,
    pub rows: usize,
    /// `#V×2` (`V = columns·rows`), px, row by row; zero on the border.
    pub displacement: Vec<[f64; 2]>,
    /// What keeping the warp within its limits took.
    pub distortion: DistortionReport,
}

impl WarpField {
    /// The warp drawn on the grid with each cell split `k × k` (≥ 1): the
    /// field's B-spline there, as [`GridWarp::deform`] makes it.
    pub fn smoothed(&self, k: usize) -> DeformedGrid {
        self.on(&FineGrid::new(self.region, self.columns, self.rows, k.max(1)))
    }

    fn on(&self, fine: &FineGrid) -> DeformedGrid {
        let smooth = grid_spline(self.columns, self.rows, &self.displacement, fine.subdivision);
        DeformedGrid {
            width: self.width,
            height: self.height,
            region: self.region,
            tri2vtx: fine.tri2vtx.clone(),
            columns: fine.columns,
            subdivision: fine.subdivision,
            deformed: smooth
                .iter()
                .zip(fine.rest.iter())
                .map(|(d, r)| [r[0] + d[0] as f32, r[1] + d[1] as f32])
                .collect(),
            rest: fine.rest.clone(),
            distortion: self.distortion,
        }
    }
}

/// A deformed grid: the displacement field of one warp, on the smooth
/// (fine) grid. Resampling a photo through it at any size gives the warped
/// photo at that size (the interactive preview at the client's display
/// size).
#[derive(Debug, Clone, PartialEq)]
pub struct DeformedGrid {
    /// The frame, px.
    pub width: usize,
    pub height: usize,
    /// The part of the frame the grid spans; the rest of the frame stays.
    pub region: Rect,
    /// `#F×3`, [`grid_tri2vtx`] of a grid `columns` vertices wide.
    pub tri2vtx: Arc<[[usize; 3]]>,
    pub columns: usize,
    /// Every `subdivision`-th row and column of vertices is the solved
    /// grid's; those between are its cubic B-spline.
    pub subdivision: usize,
    /// `#V×2` grid vertices before the warp, px of the `width × height` frame,
    /// row by row.
    pub rest: Arc<[[f32; 2]]>,
    /// `#V×2` the same vertices after it; the region's border stays.
    pub deformed: Vec<[f32; 2]>,
    /// What keeping the warp within its limits took.
    pub distortion: DistortionReport,
}

impl GridWarp {
    /// The grid of a `width × height` photo with cells of at most
    /// `options.cell` px (the frame split evenly), border vertices fixed,
    /// and one handle at each of `points: #P×2` (px) inside the frame.
    pub fn new(width: usize, height: usize, points: &[[f32; 2]], options: &WarpOptions) -> Result<Self, WarpError> {
        Self::in_region(
            width,
            height,
            Rect {
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            },
            points,
            options,
        )
    }

    /// [`GridWarp::new`] over `region` of the frame only (its border fixed):
    /// points outside it get no handle, and the rest of the frame stays.
    pub fn in_region(
        width: usize,
        height: usize,
        region: Rect,
        points: &[[f32; 2]],
        options: &WarpOptions,
    ) -> Result<Self, WarpError> {
        if width == 0 || height == 0 {
            return Err(WarpError::EmptyPhoto { width, height });
        }
        if region.x1 > width || region.y1 > height || region.width() == 0 || region.height() == 0 {
            return Err(WarpError::BadRegion { region, width, height });
        }
        if !(options.cell > 0.0 && options.cell.is_finite()) {
            return Err(WarpError::BadCell(options.cell));
        }
        if !(options.smooth_cell > 0.0 && options.smooth_cell.is_finite()) {
            return Err(WarpError::BadSmoothCell(options.smooth_cell));
        }
        let (w, h) = (region.width() as f64, region.height() as f64);
        let (ox, oy) = (region.x0 as f64, region.y0 as f64);
        let nx = (w / f64::from(options.cell)).ceil() as usize + 1;
        let ny = (h / f64::from(options.cell)).ceil() as usize + 1;
        let (hx, hy) = (w / (nx - 1) as f64, h / (ny - 1) as f64);
        let vtx2xy: Vec<[f64; 2]> = (0..nx * ny)
            .map(|v| [ox + (v % nx) as f64 * hx, oy + (v / nx) as f64 * hy])
            .collect();
        let tri2vtx = grid_tri2vtx(nx, ny);
        let border: Vec<usize> = (0..nx * ny)
            .filter(|&v| v % nx == 0 || v % nx == nx - 1 || v / nx == 0 || v / nx == ny - 1)
            .collect();

        let weight = options.weight * hx * hy;
        let (handle2point, constraints): (Vec<usize>, Vec<ArapConstraint>) = points
            .iter()
            .enumerate()
            .filter_map(|(k, p)| {
                let (tri, bary) = grid_triangle((f64::from(p[0]) - ox) / hx, (f64::from(p[1]) - oy) / hy, nx, ny)?;
                Some((k, ArapConstraint { tri, bary, weight }))
            })
            .unzip();
        let arap = Arap::precompute(&vtx2xy, &tri2vtx, &constraints, &border)?;
        let mut fixed = vec![false; nx * ny];
        for &v in &border {
            fixed[v] = true;
        }
        let bound = BoundedDistortion::new(&vtx2xy, &tri2vtx, &fixed, options.limits);
        Ok(Self {
            width,
            height,
            region,
            rest: vtx2xy,
            columns: nx,
            cell: [hx, hy],
            smooth_cell: options.smooth_cell,
            fine: Mutex::new(Vec::new()),
            arap,
            handle2point,
            num_points: points.len(),
            iterations: options.iterations,
            bound,
        })
    }

    /// The grid deformed so that each point given to `new` moves towards
    /// its `targets: #P×2` (px; those of points outside the frame unused),
    /// brought within the options' distortion limits, and smoothed onto
    /// cells of at most [`WarpOptions::smooth_cell`] px.
    pub fn deform(&self, targets: &[[f32; 2]]) -> Result<DeformedGrid, WarpError> {
        self.deform_smoothed(targets, self.smooth_cell)
    }

    /// As [`GridWarp::deform`], smoothed onto cells of at most `smooth_cell`
    /// px of the frame (larger for a preview shown smaller: what matters is
    /// the cells' size on the screen, and smaller ones cost resampling time).
    pub fn deform_smoothed(&self, targets: &[[f32; 2]], smooth_cell: f32) -> Result<DeformedGrid, WarpError> {
        if !(smooth_cell > 0.0 && smooth_cell.is_finite()) {
            return Err(WarpError::BadSmoothCell(smooth_cell));
        }
        Ok(self.smoothed(&self.solve(targets)?, smooth_cell))
    }

    /// The solved grid's displacement for `targets` (as [`GridWarp::deform`]),
    /// within the distortion limits, before its smoothing.
    pub fn solve(&self, targets: &[[f32; 2]]) -> Result<WarpField, WarpError> {
        if targets.len() != self.num_points {
            return Err(WarpError::Length {
                what: "targets",
                got: targets.len(),
                expected: self.num_points,
            });
        }
        let q: Vec<[f64; 2]> = self.handle2point.iter().map(|&k| targets[k].map(f64::from)).collect();
        let mut x = self.arap.solve(&q, self.iterations)?;
        let distortion = self.bound.apply(&mut x);
        Ok(WarpField {
            width: self.width,
            height: self.height,
            region: self.region,
            columns: self.columns,
            rows: self.rest.len() / self.columns,
            displacement: x
                .iter()
                .zip(&self.rest)
                .map(|(p, r)| [p[0] - r[0], p[1] - r[1]])
                .collect(),
            distortion,
        })
    }

    /// `field` (this grid's, from [`GridWarp::solve`]) smoothed by its
    /// cubic B-spline onto cells of at most `smooth_cell` px (> 0).
    fn smoothed(&self, field: &WarpField, smooth_cell: f32) -> DeformedGrid {
        let k = (self.cell[0].max(self.cell[1]) / f64::from(smooth_cell))
            .ceil()
            .max(1.0) as usize;
        field.on(&self.fine_grid(k))
    }

    /// The layout of the grid with each solved cell split `k × k`, made at
    /// its first use.
    fn fine_grid(&self, k: usize) -> Arc<FineGrid> {
        let mut made = self.fine.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(f) = made.iter().find(|f| f.subdivision == k) {
            return f.clone();
        }
        let fine = Arc::new(FineGrid::new(
            self.region,
            self.columns,
            self.rest.len() / self.columns,
            k,
        ));
        made.push(fine.clone());
        fine
    }

    /// Handles in use: the points given to `new` that lie in the frame.
    pub fn num_handles(&self) -> usize {
        self.handle2point.len()
    }
}

impl DeformedGrid {
    /// Where the warp takes the point `p` (px of the frame): `p` itself
    /// outside the region, else by the affine map of the grid triangle it
    /// lies in.
    pub fn forward(&self, p: [f32; 2]) -> [f32; 2] {
        let r = self.region;
        let (nx, ny) = (self.columns, self.rest.len() / self.columns);
        let (hx, hy) = (r.width() as f32 / (nx - 1) as f32, r.height() as f32 / (ny - 1) as f32);
        let (x, y) = (
            f64::from(p[0] - r.x0 as f32) / f64::from(hx),
            f64::from(p[1] - r.y0 as f32) / f64::from(hy),
        );
        let Some((tri, bary)) = grid_triangle(x, y, nx, ny) else {
            return p;
        };
        let corners = self.tri2vtx[tri];
        std::array::from_fn(|d| (0..3).map(|k| bary[k] as f32 * self.deformed[corners[k]][d]).sum())
    }

    /// `photo` (any size: it is stretched over the grid's frame) warped
    /// into `width × height`: each output pixel centre in a deformed
    /// triangle that moved finds, by the triangle's affine map, the rest
    /// position to sample the photo at (bicubically: the sub-pixel moves
    /// around an edit keep the photo's fine detail); every other pixel is
    /// the photo's own (copied when the sizes agree, sampled bilinearly when
    /// they do not).
    pub fn resample(&self, photo: &Plane<[f32; 3]>, width: usize, height: usize) -> Plane<[f32; 3]> {
        self.resample_onto(photo, scaled(photo, width, height))
    }

    /// As [`DeformedGrid::resample`], onto `base`: `photo` already scaled
    /// to the output size by [`scaled`] (which a caller showing many frames
    /// at one size keeps).
    pub fn resample_onto(&self, photo: &Plane<[f32; 3]>, base: Plane<[f32; 3]>) -> Plane<[f32; 3]> {
        let whole = [0.0, 0.0, self.width as f32, self.height as f32];
        self.resample_region_onto(photo, whole, base)
    }

    /// As [`DeformedGrid::resample_onto`], for the part `region: [x0, y0,
    /// x1, y1]` (px of the frame) of the warped photo: `base` is that part
    /// of `photo` at the output's size ([`scaled_region`]).
    pub fn resample_region_onto(
        &self,
        photo: &Plane<[f32; 3]>,
        region: [f32; 4],
        base: Plane<[f32; 3]>,
    ) -> Plane<[f32; 3]> {
        let [x0, y0, x1, y1] = region;
        let (sx, sy) = (base.width as f32 / (x1 - x0), base.height as f32 / (y1 - y0));
        let (px, py) = (
            photo.width as f32 / self.width as f32,
            photo.height as f32 / self.height as f32,
        );
        let dst: Vec<[f32; 2]> = self
            .deformed
            .iter()
            .map(|p| [(p[0] - x0) * sx, (p[1] - y0) * sy])
            .collect();
        let src: Vec<[f32; 2]> = self.rest.iter().map(|p| [p[0] * px, p[1] * py]).collect();
        let base_of = |s: [f32; 2]| [(s[0] / px - x0) * sx, (s[1] / py - y0) * sy];
        resample_piecewise_affine(photo, &src, &dst, &self.tri2vtx, base, base_of)
    }
}

/// The triangle of an `nx × ny` [`grid_tri2vtx`] grid holding the point at
/// `(x, y)` (in cells from the first vertex), and its barycentric
/// coordinates there; `None` outside the grid (or not finite).
fn grid_triangle(x: f64, y: f64, nx: usize, ny: usize) -> Option<(usize, [f64; 3])> {
    if !(x >= 0.0 && y >= 0.0 && x <= (nx - 1) as f64 && y <= (ny - 1) as f64) {
        return None;
    }
    let (i, j) = ((x as usize).min(nx - 2), (y as usize).min(ny - 2));
    let (u, v) = (x - i as f64, y - j as f64);
    // grid_tri2vtx splits cell (i, j) along the diagonal from its first
    // corner: [c, c+1, c+nx+1] below it (u ≥ v), then [c, c+nx+1, c+nx].
    let cell = 2 * (j * (nx - 1) + i);
    Some(if u >= v {
        (cell, [1.0 - u, u - v, v])
    } else {
        (cell + 1, [1.0 - v, u, v - u])
    })
}

/// `photo` at `width × height`: itself when the sizes agree, else sampled
/// bilinearly at each output pixel's centre.
pub fn scaled(photo: &Plane<[f32; 3]>, width: usize, height: usize) -> Plane<[f32; 3]> {
    if (photo.width, photo.height) == (width, height) {
        return photo.clone();
    }
    scaled_region(
        photo,
        [0.0, 0.0, photo.width as f32, photo.height as f32],
        width,
        height,
    )
}

/// The part `region: [x0, y0, x1, y1]` (photo px) of `photo` at `width ×
/// height`, sampled bilinearly at each output pixel's centre.
pub fn scaled_region(photo: &Plane<[f32; 3]>, region: [f32; 4], width: usize, height: usize) -> Plane<[f32; 3]> {
    let [x0, y0, x1, y1] = region;
    let (qx, qy) = ((x1 - x0) / width as f32, (y1 - y0) / height as f32);
    let data = (0..width * height)
        .into_par_iter()
        .map(|i| {
            sample_bilinear(
                photo,
                Vec2::new(
                    x0 + ((i % width) as f32 + 0.5) * qx,
                    y0 + ((i / width) as f32 + 0.5) * qy,
                ),
                Border::Replicate,
            )
        })
        .collect();
    Plane::from_vec(width, height, data)
}

/// Displacement (px) below which a triangle is left as the base has it (the
/// photo at its own place): 1e-3 px is at most a quarter of a grey level
/// even across a black-to-white edge.
const STILL: f32 = 1e-3;

/// `base` (the output, `width × height`) with `photo` resampled into it
/// through the piecewise-affine map taking each triangle of `tri2vtx: #F×3`
/// at `vtx2dst: #V×2` (output px) to itself at `vtx2src: #V×2` (photo px).
/// The map is injective (the grid never folds, [`GridWarp::deform`]) and
/// neighbouring triangles agree exactly on their shared edges, so each pixel
/// centre is written once.
/// Triangles whose corners move less than [`STILL`] px (in output pixels,
/// from where `base_of` says the base holds their source point) are skipped.
///
/// The shared rasterizer does this as coverage → interpolated source
/// positions → samples (`render`), three full-size buffers; at 1080p that
/// measured 2.6× slower than this. Here each triangle's rows are walked as spans
/// and the source position steps by a constant along each, as
/// `warp_affine` does, with nothing stored but the output.
fn resample_piecewise_affine(
    photo: &Plane<[f32; 3]>,
    vtx2src: &[[f32; 2]],
    vtx2dst: &[[f32; 2]],
    tri2vtx: &[[usize; 3]],
    mut base: Plane<[f32; 3]>,
    base_of: impl Fn([f32; 2]) -> [f32; 2] + Sync,
) -> Plane<[f32; 3]> {
    const BAND: usize = 16;
    let (width, height) = (base.width, base.height);
    // Each triangle's rows, found in parallel (a smooth grid has hundreds
    // of thousands), then binned by band.
    let rows: Vec<Option<(usize, usize)>> = tri2vtx
        .par_iter()
        .map(|tri| {
            // An affine displacement is largest at a corner: below STILL at
            // all three, the base is right already.
            let still = tri.iter().all(|&v| {
                let (d, b) = (vtx2dst[v], base_of(vtx2src[v]));
                (d[0] - b[0]).abs().max((d[1] - b[1]).abs()) < STILL
            });
            let ys = tri.map(|v| vtx2dst[v][1]);
            let (lo, hi) = (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]));
            if still { None } else { centres_between(lo, hi, height) }
        })
        .collect();
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); height.div_ceil(BAND)];
    for (t, r) in rows.iter().enumerate() {
        if let Some((r0, r1)) = *r {
            for bin in &mut bins[r0 / BAND..=r1 / BAND] {
                bin.push(t as u32);
            }
        }
    }
    base.data
        .par_chunks_mut(BAND * width)
        .enumerate()
        .for_each(|(b, band)| {
            let rows = b * BAND..((b + 1) * BAND).min(height);
            for &t in &bins[b] {
                let tri = tri2vtx[t as usize];
                let (d, s) = (tri.map(|v| vtx2dst[v]), tri.map(|v| vtx2src[v]));
                let Some((m, origin)) = affine(d, s) else { continue };
                let step = m.col(0).as_vec2();
                let ys = d.map(|p| p[1]);
                let Some((r0, r1)) = centres_between(ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]), height)
                else {
                    continue;
                };
                for r in r0.max(rows.start)..=r1.min(rows.end - 1) {
                    let y = r as f32 + 0.5;
                    let Some((c0, c1)) = span(d, y, width) else { continue };
                    let row = &mut band[(r - rows.start) * width..][..width];
                    let first = (m * DVec2::new(c0 as f64 + 0.5, f64::from(y)) + origin).as_vec2();
                    for (k, o) in row[c0..=c1].iter_mut().enumerate() {
                        *o = sample_bicubic(photo, first + step * k as f32);
                    }
                }
            }
        });
    base
}

/// The map `p ↦ m·p + origin` taking triangle `d` to triangle `s`, or `None`
/// if `d` is degenerate (or not finite).
fn affine(d: [[f32; 2]; 3], s: [[f32; 2]; 3]) -> Option<(DMat2, DVec2)> {
    let v = |p: [f32; 2]| DVec2::new(f64::from(p[0]), f64::from(p[1]));
    let dm = DMat2::from_cols(v(d[1]) - v(d[0]), v(d[2]) - v(d[0]));
    let sm = DMat2::from_cols(v(s[1]) - v(s[0]), v(s[2]) - v(s[0]));
    let det = dm.determinant();
    let sound = det.abs() > 1e-12 * dm.col(0).length_squared().max(dm.col(1).length_squared()); // NaN fails
    if !sound {
        return None;
    }
    let m = sm * dm.inverse();
    Some((m, v(s[0]) - m * v(d[0])))
}

/// The rows (or columns) whose pixel centres lie in `[lo, hi]`, clipped to `0..n`.
fn centres_between(lo: f32, hi: f32, n: usize) -> Option<(usize, usize)> {
    let first = (lo - 0.5).ceil().max(0.0);
    let last = (hi - 0.5).floor().min(n as f32 - 1.0);
    (first <= last).then_some((first as usize, last as usize))
}

/// The columns whose pixel centres lie in triangle `d` on the line at
/// height `y`, clipped to `0..width`. Each edge's crossing is computed from
/// its endpoints in a fixed order, so two triangles sharing the edge agree
/// on it exactly and leave no gap between them.
fn span(d: [[f32; 2]; 3], y: f32, width: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for k in 0..3 {
        let (a, b) = (d[k], d[(k + 1) % 3]);
        let (a, b) = if (a[1], a[0]) <= (b[1], b[0]) { (a, b) } else { (b, a) };
        if a[1] <= y && y <= b[1] && a[1] < b[1] {
            let x = a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    centres_between(lo, hi, width)
}

/// 3dWarping for one photo: the grid factored for handles at M's visible,
/// front-facing vertices and its anchors.
#[derive(Debug)]
pub struct Warping3d {
    /// `#V`: whether the photo shows each vertex of M.
    seen: Vec<bool>,
    grid: GridWarp,
    /// `#H` vertices of M driving the warp, in the order of the handles.
    drivers: Vec<usize>,
    /// `#H×2`: where they lie in M, px.
    points: Vec<[f32; 2]>,
    /// `#H`: the vertex whose displacement each driver takes: itself, or for
    /// an anchor its silhouette vertex (the nearest visible one if hidden).
    follow: Vec<usize>,
    /// `#V×2`: M, px.
    m: Vec<[f32; 2]>,
    /// The smoothed field's cell at the photo's size, px:
    /// [`WarpOptions::smooth_cell`], grown with a face whose solved cells
    /// are larger than [`WarpOptions::cell`].
    smooth_cell: f32,
}

impl Warping3d {
    /// Precomputes for a `width × height` photo and the mesh M,
    /// `m: #V×3` (photo px; z as the fit gives it, negative towards the
    /// camera), `tri2vtx: #F×3` (wound as the face mesh is), and the
    /// `anchors` (the skirt's ring, which carries the background), which
    /// drive the warp whether they face the camera or not. Each anchor moves
    /// as the silhouette vertex it extends (the nearest vertex that is not an
    /// anchor) moves, and that vertex drives the warp too, when the depth
    /// buffer does not hide it: the photo's outline goes where M_c's is, even
    /// where M turns away from the camera. An anchor whose silhouette vertex
    /// is hidden (the far cheek of a turned face) moves as the nearest
    /// visible front-facing vertex does.
    pub fn new(
        width: usize,
        height: usize,
        m: &[[f32; 3]],
        tri2vtx: &[[usize; 3]],
        anchors: &[usize],
        options: &WarpOptions,
    ) -> Result<Self, WarpError> {
        if width == 0 || height == 0 {
            return Err(WarpError::EmptyPhoto { width, height });
        }
        check_mesh(m.len(), tri2vtx, anchors)?;
        let mut is_anchor = vec![false; m.len()];
        for &a in anchors {
            is_anchor[a] = true;
        }
        let normals = per_vertex_normals(m, tri2vtx);
        let open = unhidden(width, height, m, tri2vtx, options.depth_tolerance);
        let m2: Vec<[f32; 2]> = m.iter().map(|p| [p[0], p[1]]).collect();
        let dist2 = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
        let nearest = |v: usize, among: &mut dyn Iterator<Item = usize>| {
            among.min_by(|&a, &b| dist2(m2[a], m2[v]).total_cmp(&dist2(m2[b], m2[v])))
        };
        let visible: Vec<usize> = (0..m.len())
            .filter(|&v| !is_anchor[v] && open[v] && normals[v][2] < 0.0)
            .collect();
        // Each anchor's silhouette vertex, where it is seen.
        let outline: Vec<Option<usize>> = anchors
            .iter()
            .map(|&a| nearest(a, &mut (0..m.len()).filter(|&v| !is_anchor[v])).filter(|&v| open[v]))
            .collect();
        let mut drivers: Vec<usize> = visible
            .iter()
            .chain(anchors)
            .chain(outline.iter().flatten())
            .copied()
            .collect();
        drivers.sort_unstable();
        drivers.dedup();
        let points: Vec<[f32; 2]> = drivers.iter().map(|&v| m2[v]).collect();
        let follow = drivers
            .iter()
            .map(|&v| match anchors.iter().position(|&a| a == v) {
                Some(k) => outline[k]
                    .or_else(|| nearest(v, &mut visible.iter().copied()))
                    .unwrap_or(v),
                None => v,
            })
            .collect();
        // The face's surroundings: its box grown by its longer side.
        let region =
            Rect::around(m.iter().map(|p| [p[0], p[1]]), 1.0, 0.0, width, height).ok_or(WarpError::FaceOutside)?;
        let (lo, hi) = m2.iter().fold(([f32::MAX; 2], [f32::MIN; 2]), |(lo, hi), p| {
            ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
        });
        let side = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        if !(options.cell > 0.0 && options.cell.is_finite()) {
            return Err(WarpError::BadCell(options.cell));
        }
        let cell = options
            .cell
            .min(side / options.cells_per_face)
            .max(side / options.max_cells_per_face);
        let grid = GridWarp::in_region(width, height, region, &points, &WarpOptions { cell, ..*options })?;
        Ok(Self {
            seen: open,
            grid,
            drivers,
            points,
            follow,
            m: m2,
            smooth_cell: options.smooth_cell * (cell / options.cell).max(1.0),
        })
    }

    /// The deformed grid for M_c, `mc: #V×3` (photo px): the displacement
    /// field, for resampling at any size.
    pub fn deform(&self, mc: &[[f32; 3]]) -> Result<DeformedGrid, WarpError> {
        self.deform_for(mc, 1.0)
    }

    /// As [`Warping3d::deform`], for resampling at `scale` (≤ 1) times the
    /// photo's size: smoothed onto cells of [`WarpOptions::smooth_cell`]
    /// px at that size, not the photo's (or, for a large face, of its
    /// coarsened cell at the photo's size, whichever is larger).
    pub fn deform_for(&self, mc: &[[f32; 3]], scale: f32) -> Result<DeformedGrid, WarpError> {
        let targets = self.targets(mc)?;
        let scale = if scale > 0.0 && scale < 1.0 { scale } else { 1.0 };
        self.grid
            .deform_smoothed(&targets, self.smooth_cell.max(self.grid.smooth_cell / scale))
    }

    /// The warp M → M_c as solved, before its smoothing (see [`WarpField`]).
    pub fn field(&self, mc: &[[f32; 3]]) -> Result<WarpField, WarpError> {
        self.grid.solve(&self.targets(mc)?)
    }

    /// Where each handle point goes: moved as its vertex of M moves in M_c.
    fn targets(&self, mc: &[[f32; 3]]) -> Result<Vec<[f32; 2]>, WarpError> {
        if mc.len() != self.m.len() {
            return Err(WarpError::Length {
                what: "mc",
                got: mc.len(),
                expected: self.m.len(),
            });
        }
        Ok(self
            .points
            .iter()
            .zip(&self.follow)
            .map(|(p, &f)| [p[0] + mc[f][0] - self.m[f][0], p[1] + mc[f][1] - self.m[f][1]])
            .collect())
    }

    /// I^b_c: `photo` warped by M → M_c, at the photo's size.
    pub fn warp(&self, photo: &Plane<[f32; 3]>, mc: &[[f32; 3]]) -> Result<Plane<[f32; 3]>, WarpError> {
        Ok(self.deform(mc)?.resample(photo, photo.width, photo.height))
    }

    /// `#V`: whether the photo shows each vertex of M, whichever way it
    /// faces ([`unhidden`]).
    pub fn seen(&self) -> &[bool] {
        &self.seen
    }

    /// The vertices of M that drive the warp, sorted.
    pub fn drivers(&self) -> &[usize] {
        &self.drivers
    }

    /// How many of them lie in the photo and so have a handle.
    pub fn num_handles(&self) -> usize {
        self.grid.num_handles()
    }
}

/// The "2D-Warping" baseline: `photo` warped by the same grid, each of
/// `points: #P×2` (the sketch's curve points before the edit, px) pulled to
/// its `targets: #P×2` (after it), with no 3D information.
pub fn warp_2d(
    photo: &Plane<[f32; 3]>,
    points: &[[f32; 2]],
    targets: &[[f32; 2]],
    options: &WarpOptions,
) -> Result<Plane<[f32; 3]>, WarpError> {
    let grid = GridWarp::new(photo.width, photo.height, points, options)?;
    Ok(grid.deform(targets)?.resample(photo, photo.width, photo.height))
}

/// The vertices of `m: #V×3` whose normal faces the camera (z < 0, with the
/// face mesh's winding) and which the depth buffer does not hide
/// ([`unhidden`]); sorted. (`width × height` must not be empty.)
pub fn visible_front_facing(
    width: usize,
    height: usize,
    m: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    depth_tolerance: f32,
) -> Vec<usize> {
    let normals = per_vertex_normals(m, tri2vtx);
    let open = unhidden(width, height, m, tri2vtx, depth_tolerance);
    (0..m.len()).filter(|&v| normals[v][2] < 0.0 && open[v]).collect()
}

/// `#V`: whether each vertex of `m: #V×3` is seen, whichever way it faces:
/// the depth buffer of the mesh, rendered into `width × height`, shows at its
/// pixel one of its own triangles, or one less than `depth_tolerance` of the
/// mesh's width in front of it, or nothing.
pub fn unhidden(
    width: usize,
    height: usize,
    m: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    depth_tolerance: f32,
) -> Vec<bool> {
    let coverage = rasterize(width, height, m, tri2vtx);
    let vtx2z: Vec<[f32; 1]> = m.iter().map(|p| [p[2]]).collect();
    let depth = coverage.interpolate(tri2vtx, &vtx2z);
    let (lo, hi) = m.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p[0]), hi.max(p[0]))
    });
    let tolerance = depth_tolerance * (hi - lo);
    (0..m.len())
        .map(|v| {
            let p = m[v];
            // Pixels outside the photo hide nothing, nor do uncovered ones,
            // nor the vertex's own triangles (whatever the depth at the
            // pixel centre on a steep one).
            let hidden = p[0] >= 0.0 && p[1] >= 0.0 && (p[0] as usize) < width && (p[1] as usize) < height && {
                let i = p[1] as usize * width + p[0] as usize;
                let t = coverage.tri[i];
                t != UNCOVERED && !tri2vtx[t as usize].contains(&v) && depth.data[i][0] < p[2] - tolerance
            };
            !hidden
        })
        .collect()
}

/// Vertex indices of `tri2vtx` and `anchors` in range for `n` vertices.
fn check_mesh(n: usize, tri2vtx: &[[usize; 3]], anchors: &[usize]) -> Result<(), WarpError> {
    for (tri, t) in tri2vtx.iter().enumerate() {
        if let Some(&vtx) = t.iter().find(|&&v| v >= n) {
            return Err(WarpError::VertexOutOfRange { tri, vtx, n });
        }
    }
    match anchors.iter().position(|&v| v >= n) {
        Some(k) => Err(WarpError::AnchorOutOfRange { k, vtx: anchors[k], n }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 200;
    const H: usize = 150;

    /// A photo with texture everywhere (so any displacement shows) and a
    /// dark disc of radius 6 at `(100, 75)`, the feature to track.
    fn photo() -> Plane<[f32; 3]> {
        let data = (0..W * H)
            .map(|i| {
                let (x, y) = ((i % W) as f32 + 0.5, (i / W) as f32 + 0.5);
                if (x - 100.0).hypot(y - 75.0) < 6.0 {
                    [0.0, 0.0, 0.0]
                } else {
                    [
                        150.0 + 60.0 * (0.3 * x).sin(),
                        150.0 + 60.0 * (0.23 * y).cos(),
                        128.0 + 50.0 * (0.1 * (x + y)).sin(),
                    ]
                }
            })
            .collect();
        Plane::from_vec(W, H, data)
    }

    /// A 17×15 "face": vertices every 5 px over `[60, 140]×[40, 110]`, a
    /// dome nearer the camera in the middle (z < 0), wound as the face mesh
    /// is; its outer ring is the anchors.
    fn face() -> (Vec<[f32; 3]>, Vec<[usize; 3]>, Vec<usize>) {
        let (nx, ny) = (17, 15);
        let m = (0..nx * ny)
            .map(|v| {
                let (x, y) = (60.0 + 5.0 * (v % nx) as f32, 40.0 + 5.0 * (v / nx) as f32);
                let r2 = ((x - 100.0) / 40.0).powi(2) + ((y - 75.0) / 35.0).powi(2);
                [x, y, -30.0 * (1.0 - r2).max(0.0)]
            })
            .collect();
        let t = grid_tri2vtx(nx, ny).into_iter().map(|[a, b, c]| [a, c, b]).collect();
        let ring = (0..nx * ny)
            .filter(|&v| v % nx == 0 || v % nx == nx - 1 || v / nx == 0 || v / nx == ny - 1)
            .collect();
        (m, t, ring)
    }

    /// The centroid of the dark pixels.
    fn dark_centroid(img: &Plane<[f32; 3]>) -> [f32; 2] {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        for (i, p) in img.data.iter().enumerate() {
            if p.iter().sum::<f32>() < 60.0 {
                sx += (i % img.width) as f32 + 0.5;
                sy += (i / img.width) as f32 + 0.5;
                n += 1.0;
            }
        }
        assert!(n > 50.0, "the feature is lost");
        [sx / n, sy / n]
    }

    fn max_abs_diff(a: &Plane<[f32; 3]>, b: &Plane<[f32; 3]>) -> f32 {
        a.data
            .iter()
            .zip(&b.data)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0, f32::max)
    }

    #[test]
    fn zero_displacement_gives_back_the_photo() {
        let (m, t, ring) = face();
        let img = photo();
        for cell in [7.0, 16.0] {
            let warp = Warping3d::new(
                W,
                H,
                &m,
                &t,
                &ring,
                &WarpOptions {
                    cell,
                    ..Default::default()
                },
            )
            .unwrap();
            let out = warp.warp(&img, &m).unwrap();
            assert_eq!((out.width, out.height), (W, H));
            assert!(max_abs_diff(&out, &img) < 0.5, "{}", max_abs_diff(&out, &img));
            let d = warp.deform(&m).unwrap();
            let moved = d
                .rest
                .iter()
                .zip(&d.deformed)
                .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(0.0, f32::max);
            assert!(moved < 1e-3, "{moved}");
        }
        let points: Vec<[f32; 2]> = m.iter().map(|p| [p[0], p[1]]).collect();
        let out = warp_2d(&img, &points, &points, &WarpOptions::default()).unwrap();
        assert!(max_abs_diff(&out, &img) < 0.5);
    }

    #[test]
    fn beyond_the_face_s_surroundings_the_photo_is_untouched() {
        // The same face in a frame three times as large: its surroundings
        // (its box grown by its size, 80 px) end at x = 220, y = 190.
        let (m, t, ring) = face();
        let (w, h) = (3 * W, 3 * H);
        let img = Plane::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| [(i % w) as f32 * 0.4, (i / w) as f32 * 0.5, 90.0])
                .collect(),
        );
        let warp = Warping3d::new(w, h, &m, &t, &ring, &WarpOptions::default()).unwrap();
        let mc: Vec<[f32; 3]> = m
            .iter()
            .map(|p| {
                [
                    p[0] + 6.0 * (-((p[0] - 100.0).powi(2) + (p[1] - 75.0).powi(2)) / 400.0).exp(),
                    p[1],
                    p[2],
                ]
            })
            .collect();
        let out = warp.warp(&img, &mc).unwrap();
        let (mut inside, mut outside) = (0.0f32, 0.0f32);
        for y in 0..h {
            for x in 0..w {
                let d = (0..3)
                    .map(|k| (out.get(x, y)[k] - img.get(x, y)[k]).abs())
                    .fold(0.0, f32::max);
                if x >= 220 || y >= 190 {
                    outside = outside.max(d)
                } else {
                    inside = inside.max(d)
                }
            }
        }
        assert_eq!(outside, 0.0);
        assert!(inside > 1.0, "{inside}");
        // A preview at half size agrees: untouched there too, the photo scaled.
        let half = warp.deform(&mc).unwrap().resample(&img, w / 2, h / 2);
        let p = half.get(250, 180);
        let q = sample_bilinear(&img, Vec2::new(501.0, 361.0), Border::Replicate);
        assert!((0..3).all(|k| (p[k] - q[k]).abs() < 1e-4), "{p:?} vs {q:?}");
    }

    #[test]
    fn a_region_pushed_right_moves_right_and_the_frame_stays() {
        let (m, t, ring) = face();
        let img = photo();
        // Cells of 8 px, so that the grid can follow the 25 px wide push.
        let warp = Warping3d::new(
            W,
            H,
            &m,
            &t,
            &ring,
            &WarpOptions {
                cell: 8.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(warp.num_handles() > 200, "{}", warp.num_handles());
        // Inside the ring, everything within 12 px of the feature moves 8 px
        // right, less and less out to 30 px; the ring stays, as caricRecon
        // keeps it.
        let mc: Vec<[f32; 3]> = m
            .iter()
            .map(|p| {
                let r = (p[0] - 100.0).hypot(p[1] - 75.0);
                [p[0] + 8.0 * ((30.0 - r) / 18.0).clamp(0.0, 1.0), p[1], p[2]]
            })
            .collect();
        let out = warp.warp(&img, &mc).unwrap();
        assert!(out.data.iter().flatten().all(|c| c.is_finite()));
        assert_eq!((out.width, out.height), (W, H));
        let [x, y] = dark_centroid(&out);
        let [x0, y0] = dark_centroid(&img);
        assert!(
            (x - x0 - 8.0).abs() < 1.5 && (y - y0).abs() < 0.5,
            "({x0}, {y0}) → ({x}, {y})"
        );

        let d = warp.deform(&mc).unwrap();
        for (p, q) in d.rest.iter().zip(&d.deformed) {
            let on_border = p[0] == 0.0 || p[1] == 0.0 || p[0] == W as f32 || p[1] == H as f32;
            if on_border {
                assert_eq!(p, q);
            }
        }
        for &(x, y) in &[(0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1)] {
            let (p, q) = (out.get(x, y), img.get(x, y));
            assert!(
                (0..3).all(|k| (p[k] - q[k]).abs() < 1e-2),
                "corner ({x}, {y}): {p:?} vs {q:?}"
            );
        }
        // Far from the face (beyond the ring, towards the frame) the photo
        // changes much less than at the feature.
        let far = (0..W).map(|x| {
            (0..3)
                .map(|k| (out.get(x, 5)[k] - img.get(x, 5)[k]).abs())
                .fold(0.0, f32::max)
        });
        assert!(far.fold(0.0, f32::max) < 10.0);

        // The preview: the same field at half size is the photo, halved, moved
        // by half as much.
        let half = d.resample(&img, W / 2, H / 2);
        assert_eq!((half.width, half.height), (W / 2, H / 2));
        let [hx, _] = dark_centroid_at_half(&half);
        assert!((2.0 * hx - x).abs() < 2.0, "{hx} at half size vs {x}");
    }

    /// [`dark_centroid`] for the half-size preview, whose disc covers fewer pixels.
    fn dark_centroid_at_half(img: &Plane<[f32; 3]>) -> [f32; 2] {
        let dark: Vec<usize> = (0..img.data.len())
            .filter(|&i| img.data[i].iter().sum::<f32>() < 150.0)
            .collect();
        assert!(dark.len() > 10);
        let n = dark.len() as f32;
        [
            dark.iter().map(|&i| (i % img.width) as f32 + 0.5).sum::<f32>() / n,
            dark.iter().map(|&i| (i / img.width) as f32 + 0.5).sum::<f32>() / n,
        ]
    }

    #[test]
    fn span_resampling_agrees_with_the_shared_rasterizer_and_leaves_no_gaps() {
        let (m, t, ring) = face();
        let img = photo();
        let warp = Warping3d::new(
            W,
            H,
            &m,
            &t,
            &ring,
            &WarpOptions {
                cell: 9.0,
                ..Default::default()
            },
        )
        .unwrap();
        // A swirl of up to 6 px: no folds, every triangle sheared differently.
        let mc: Vec<[f32; 3]> = m
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - 100.0, p[1] - 75.0);
                let f = 0.15 * (1.0 - dx.hypot(dy) / 40.0).max(0.0);
                [p[0] - f * dy, p[1] + f * dx, p[2]]
            })
            .collect();
        let d = warp.deform(&mc).unwrap();
        let ours = d.resample(&img, W, H);
        let vtx2xyz: Vec<[f32; 3]> = d.deformed.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let reference = crate::render::render(&img, &d.rest, None, &vtx2xyz, &d.tri2vtx, W, H);
        assert!(
            reference.mask.data.iter().all(|&c| c),
            "the deformed grid covers the frame"
        );
        assert!(
            max_abs_diff(&ours, &reference.color) < 0.05,
            "{}",
            max_abs_diff(&ours, &reference.color)
        );
    }

    #[test]
    fn the_solved_field_smoothed_by_its_client_is_the_deformed_grid() {
        // What a client drawing the warp itself gets (the field, before its
        // smoothing) gives, smoothed at the same subdivision, the grid the
        // daemon resamples; and at another subdivision, the same spline.
        let points: Vec<[f32; 2]> = (0..9).map(|k| [40.0 + 15.0 * k as f32, 75.0]).collect();
        let targets: Vec<[f32; 2]> = points
            .iter()
            .enumerate()
            .map(|(k, p)| [p[0] + k as f32, p[1] + 3.0])
            .collect();
        let grid = GridWarp::new(W, H, &points, &WarpOptions::default()).unwrap();
        let field = grid.solve(&targets).unwrap();
        assert_eq!(field.displacement.len(), field.columns * field.rows);
        assert!(
            field.displacement.iter().any(|d| d[0].abs() > 1.0),
            "the points moved the grid"
        );
        let daemon = grid.deform(&targets).unwrap();
        assert_eq!(field.smoothed(daemon.subdivision), daemon);
        let twice = field.smoothed(2 * daemon.subdivision);
        for (v, p) in daemon.deformed.iter().enumerate() {
            let (i, j) = (v % daemon.columns, v / daemon.columns);
            let q = twice.deformed[2 * j * twice.columns + 2 * i];
            assert!(
                (p[0] - q[0]).abs() < 1e-4 && (p[1] - q[1]).abs() < 1e-4,
                "{p:?} vs {q:?}"
            );
        }
    }

    /// The largest turn (radians) between consecutive segments of the
    /// horizontal line `y` of the frame mapped by `grid`, sampled every px.
    fn sharpest_turn(grid: &DeformedGrid, y: f32) -> f32 {
        let pts: Vec<[f32; 2]> = (20..180).map(|x| grid.forward([x as f32 + 0.5, y])).collect();
        pts.windows(3)
            .map(|w| {
                let (a, b) = (
                    [w[1][0] - w[0][0], w[1][1] - w[0][1]],
                    [w[2][0] - w[1][0], w[2][1] - w[1][1]],
                );
                (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]).abs()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_straight_line_bends_gradually_where_the_piecewise_warp_kinks_it() {
        // Points on a line pulled alternately up and down by 4 px: the
        // solved grid (16 px cells) takes each cell's own affine map.
        let points: Vec<[f32; 2]> = (0..9).map(|k| [40.0 + 15.0 * k as f32, 75.0]).collect();
        let targets: Vec<[f32; 2]> = points
            .iter()
            .enumerate()
            .map(|(k, p)| [p[0], p[1] + if k % 2 == 0 { 4.0 } else { -4.0 }])
            .collect();
        let options = WarpOptions {
            cell: 16.0,
            ..Default::default()
        };
        let smooth = GridWarp::new(W, H, &points, &options)
            .unwrap()
            .deform(&targets)
            .unwrap();
        let piecewise = GridWarp::new(
            W,
            H,
            &points,
            &WarpOptions {
                smooth_cell: 16.0,
                ..options
            },
        )
        .unwrap()
        .deform(&targets)
        .unwrap();
        assert_eq!((piecewise.subdivision, smooth.subdivision), (1, 4));
        for y in [70.5, 75.5, 80.5] {
            let (s, p) = (sharpest_turn(&smooth, y), sharpest_turn(&piecewise, y));
            assert!(s < 0.5 * p, "line {y}: turns by {s} rad smoothed, {p} piecewise");
        }
        // The smoothing keeps the warp within its limits and its border still.
        for g in [&smooth, &piecewise] {
            for t in g.tri2vtx.iter() {
                let j = caric_geometry::deformation_gradient(
                    t.map(|v| g.rest[v].map(f64::from)),
                    t.map(|v| g.deformed[v].map(f64::from)),
                );
                assert!(j.is_some_and(|j| options.limits.admits(j, 1.0)), "{j:?}");
            }
        }
        for (r, d) in smooth.rest.iter().zip(&smooth.deformed) {
            let on_border = [r[0], r[1]]
                .iter()
                .zip([W, H])
                .any(|(&c, n)| c.abs() < 1e-3 || (c - n as f32).abs() < 1e-3);
            if on_border {
                assert!(
                    (r[0] - d[0]).abs() < 1e-4 && (r[1] - d[1]).abs() < 1e-4,
                    "{r:?} → {d:?}"
                );
            }
        }
    }

    #[test]
    fn the_2d_baseline_moves_the_points_it_is_given() {
        let img = photo();
        // A ring of sketch points around the feature, pulled 6 px down.
        let points: Vec<[f32; 2]> = (0..24)
            .map(|k| (k as f32 * std::f32::consts::TAU / 24.0).sin_cos())
            .map(|(s, c)| [100.0 + 9.0 * c, 75.0 + 9.0 * s])
            .collect();
        let targets: Vec<[f32; 2]> = points.iter().map(|p| [p[0], p[1] + 6.0]).collect();
        let out = warp_2d(&img, &points, &targets, &WarpOptions::default()).unwrap();
        let [x, y] = dark_centroid(&out);
        assert!((x - 100.0).abs() < 0.5 && (y - 81.0).abs() < 1.5, "({x}, {y})");
    }

    #[test]
    fn only_visible_front_facing_vertices_drive() {
        let (m, t, _) = face();
        let all = visible_front_facing(W, H, &m, &t, 0.01);
        // The dome faces the camera everywhere but on its flat rim, which
        // faces it too (normal straight at the camera).
        assert_eq!(all.len(), m.len());
        let flipped: Vec<[usize; 3]> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
        assert!(visible_front_facing(W, H, &m, &flipped, 0.01).is_empty());
        // A second copy 50 px behind, a little smaller so that the first
        // covers every vertex of it: front-facing, but hidden.
        let n = m.len();
        let mut two = m.clone();
        two.extend(
            m.iter()
                .map(|p| [100.0 + 0.9 * (p[0] - 100.0), 75.0 + 0.9 * (p[1] - 75.0), p[2] + 50.0]),
        );
        let mut t2 = t.clone();
        t2.extend(t.iter().map(|tri| tri.map(|v| v + n)));
        let seen = visible_front_facing(W, H, &two, &t2, 0.01);
        assert_eq!(seen, (0..n).collect::<Vec<_>>());
    }

    #[test]
    fn bad_input_is_an_error() {
        let (m, t, ring) = face();
        let o = WarpOptions::default();
        assert_eq!(
            Warping3d::new(0, H, &m, &t, &ring, &o).unwrap_err(),
            WarpError::EmptyPhoto { width: 0, height: H }
        );
        let bad_cell = WarpOptions { cell: -1.0, ..o };
        assert_eq!(
            Warping3d::new(W, H, &m, &t, &ring, &bad_cell).unwrap_err(),
            WarpError::BadCell(-1.0)
        );
        let bad_smooth = WarpOptions {
            smooth_cell: f32::NAN,
            ..o
        };
        assert!(
            matches!(Warping3d::new(W, H, &m, &t, &ring, &bad_smooth).unwrap_err(), WarpError::BadSmoothCell(c) if c.is_nan())
        );
        let n = m.len();
        assert_eq!(
            Warping3d::new(W, H, &m, &[[0, 1, n]], &ring, &o).unwrap_err(),
            WarpError::VertexOutOfRange { tri: 0, vtx: n, n }
        );
        assert_eq!(
            Warping3d::new(W, H, &m, &t, &[3, n + 2], &o).unwrap_err(),
            WarpError::AnchorOutOfRange { k: 1, vtx: n + 2, n }
        );
        let warp = Warping3d::new(W, H, &m, &t, &ring, &o).unwrap();
        assert_eq!(
            warp.deform(&m[1..]).unwrap_err(),
            WarpError::Length {
                what: "mc",
                got: n - 1,
                expected: n
            }
        );
        let mut nan = m.clone();
        nan[100][0] = f32::NAN;
        assert!(matches!(
            warp.deform(&nan).unwrap_err(),
            WarpError::Arap(ArapError::NonFiniteTarget { .. })
        ));
        // Points outside the frame have no handle, and no points at all is
        // the identity (the border holds the grid).
        let grid = GridWarp::new(W, H, &[[-5.0, 3.0], [f32::NAN, 1.0], [10.0, 10.0]], &o).unwrap();
        assert_eq!(grid.num_handles(), 1);
        assert!(GridWarp::new(W, H, &[], &o).unwrap().deform(&[]).is_ok());
    }
}

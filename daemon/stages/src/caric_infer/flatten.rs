//! Information flattening (§4.2, the paper's Fig. "information flattening"):
//! everything caricNet reads, rasterized into `MAP_SIZE×MAP_SIZE` maps over
//! the refined mesh's UV domain (u right, v down), row-major.
//!
//! * `L_d` (3 channels) and `L_m` (1): direction and magnitude of the
//!   mean-curvature normal δ_i = (L x)_i / a_i of M at every vertex (L the
//!   cotangent Laplacian, a_i the vertex's lumped area), in the face's
//!   canonical frame (rotation removed, mm), so L_m is in 1/mm.
//! * `S_d` (2) and `S_m` (1): for every point of the sketch's curves, its
//!   displacement from the same point of the average face's curves, in the
//!   canonical frame's view plane (front: x, y; side: z, y), direction and
//!   mm, drawn along the curves in UV; zero off the curves.
//! * λ (1): one scale per vertex, unitless; [`Flattener::sample`] takes a
//!   map back to vertices.
//!
//! Pixels outside the face layout (and in the eye and mouth holes) are zero.

use caric_geometry::{UvRaster, cotmatrix, laplacian_coordinates, massmatrix_barycentric};
use glam::{Vec2, Vec3};

use crate::face_topology::FaceTopology;
use crate::shape_rec::FaceFrame;
use crate::sketch::{View, view_curves};

/// Side of every map: the λ field is smooth, and caricNet's budget (10 ms on
/// two cores) fits a 64² input (a 2M-parameter U-Net at 64² ran in
/// 2.5–3.3 ms through onnxruntime on two threads, against 7.5–8.3 ms at
/// 128²; models/caricnet/REPORT.md has the network as trained).
pub const MAP_SIZE: usize = 64;

/// Pixels of dilation beyond the layout's edge, so bilinear sampling at
/// boundary vertices reads no empty pixel.
const DILATE: usize = 2;

/// A sketch point: curve vertex `vtx` drawn at `at` in its view's pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SketchPoint {
    pub vtx: usize,
    pub at: [f32; 2],
}

/// The rasterization of the refined mesh's UV layout, built once.
pub struct Flattener {
    raster: UvRaster,
    /// Refined-mesh UVs, `#V'×2`.
    vtx2uv: Vec<[f32; 2]>,
    tri2vtx: Vec<[usize; 3]>,
    /// Per view, each curve's vertex list and whether it is closed.
    curves: [Vec<(bool, Vec<usize>)>; 2],
}

impl Flattener {
    pub fn new(topology: &FaceTopology) -> Self {
        let level = &topology.refined;
        let curves = [View::Front, View::Side].map(|v| {
            view_curves(level, v)
                .into_iter()
                .map(|(_, c)| (c.closed, c.vertices))
                .collect()
        });
        Self {
            raster: UvRaster::new(&level.vtx2uv, &level.tri2vtx, MAP_SIZE, DILATE),
            vtx2uv: level.vtx2uv.clone(),
            tri2vtx: level.tri2vtx.clone(),
            curves,
        }
    }

    pub fn num_vertices(&self) -> usize {
        self.vtx2uv.len()
    }

    /// Whether each pixel lies on the face layout, `#MAP_SIZE²`.
    pub fn covered(&self) -> &[bool] {
        &self.raster.covered
    }

    /// `(L_d, L_m)` of the refined mesh `vtx2xyz: #V'×3` (photo pixels; a
    /// skirted mesh's ring is ignored) with `frame`.
    pub fn laplacian_maps(&self, vtx2xyz: &[[f32; 3]], frame: &FaceFrame) -> (Vec<[f32; 3]>, Vec<[f32; 1]>) {
        let canon: Vec<[f64; 3]> = vtx2xyz[..self.num_vertices()]
            .iter()
            .map(|&p| frame.to_canonical(Vec3::from(p)).as_dvec3().to_array())
            .collect();
        let l = cotmatrix(&canon, &self.tri2vtx);
        let area = massmatrix_barycentric(&canon, &self.tri2vtx);
        let delta = laplacian_coordinates(&l, &canon);
        let (dir, mag): (Vec<[f32; 3]>, Vec<[f32; 1]>) = delta
            .iter()
            .zip(&area)
            .map(|(d, &a)| {
                let v = Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32) / (a as f32).max(1e-9);
                (v.normalize_or_zero().to_array(), [v.length()])
            })
            .unzip();
        // Interpolating unit vectors shortens them: renormalize per pixel.
        let dir_map = self
            .raster
            .flatten(&dir)
            .into_iter()
            .map(|d| Vec3::from(d).normalize_or_zero().to_array())
            .collect();
        (dir_map, self.raster.flatten(&mag))
    }

    /// M0's vertex positions as a map (canonical mm), the face input of the
    /// caricNet-Vertex ablation in place of L_d, L_m.
    pub fn position_map(&self, vtx2xyz: &[[f32; 3]], frame: &FaceFrame) -> Vec<[f32; 3]> {
        let canon: Vec<[f32; 3]> = vtx2xyz[..self.num_vertices()]
            .iter()
            .map(|&p| frame.to_canonical(Vec3::from(p)).to_array())
            .collect();
        self.raster.flatten(&canon)
    }

    /// `(S_d, S_m)` of `points` drawn in `view`, against `average: #V'×3`
    /// (the average face, canonical mm). A front point's photo pixels are
    /// taken to the canonical frame with `frame` at the depth of its vertex
    /// in `vtx2xyz: #V'×3`; a side point's pixels are canonical (z, y)
    /// already, up to the frame's centre and scale.
    pub fn sketch_maps(
        &self,
        view: View,
        points: &[SketchPoint],
        vtx2xyz: &[[f32; 3]],
        frame: &FaceFrame,
        average: &[[f32; 3]],
    ) -> (Vec<[f32; 2]>, Vec<[f32; 1]>) {
        let n = self.num_vertices();
        let mut disp: Vec<Option<Vec2>> = vec![None; n];
        for p in points.iter().filter(|p| p.vtx < n) {
            let at = match view {
                View::Front => {
                    // The drawn point at its vertex's depth, into the canonical frame.
                    let photo = Vec3::new(p.at[0], p.at[1], vtx2xyz[p.vtx][2]);
                    let q = frame.to_canonical(photo);
                    Vec2::new(q.x, q.y)
                }
                // Side view pixels are (t_x + c_z, t_y + c_y) in photo pixels.
                View::Side => Vec2::new(p.at[0] - frame.translation.x, p.at[1] - frame.translation.y) / frame.scale,
            };
            let a = Vec3::from(average[p.vtx]);
            let reference = match view {
                View::Front => Vec2::new(a.x, a.y),
                View::Side => Vec2::new(a.z, a.y),
            };
            disp[p.vtx] = Some(at - reference);
        }
        let size = MAP_SIZE;
        let mut dir = vec![[0.0f32; 2]; size * size];
        let mut mag = vec![[0.0f32; 1]; size * size];
        let curves = &self.curves[match view {
            View::Front => 0,
            View::Side => 1,
        }];
        for (closed, vertices) in curves {
            let k = vertices.len();
            let pairs = if *closed { k } else { k - 1 };
            for i in 0..pairs {
                let (a, b) = (vertices[i], vertices[(i + 1) % k]);
                let (Some(da), Some(db)) = (disp[a], disp[b]) else {
                    continue;
                };
                let (ua, ub) = (
                    Vec2::from(self.vtx2uv[a]) * size as f32,
                    Vec2::from(self.vtx2uv[b]) * size as f32,
                );
                // Half-pixel steps along the segment in the map.
                let steps = ((ub - ua).length() * 2.0).ceil().max(1.0) as usize;
                for s in 0..=steps {
                    let t = s as f32 / steps as f32;
                    let (p, d) = (ua.lerp(ub, t), da.lerp(db, t));
                    let (x, y) = (p.x.floor() as i64, p.y.floor() as i64);
                    if x < 0 || y < 0 || x >= size as i64 || y >= size as i64 {
                        continue;
                    }
                    let o = y as usize * size + x as usize;
                    dir[o] = d.normalize_or_zero().to_array();
                    mag[o] = [d.length()];
                }
            }
        }
        (dir, mag)
    }

    /// A per-vertex field (`#V'`, or more: a skirted mesh's ring is ignored)
    /// as a map.
    pub fn flatten(&self, vtx2val: &[f32]) -> Vec<[f32; 1]> {
        let v: Vec<[f32; 1]> = vtx2val[..self.num_vertices()].iter().map(|&x| [x]).collect();
        self.raster.flatten(&v)
    }

    /// A map sampled back at every refined vertex (`#V'`).
    pub fn sample(&self, map: &[[f32; 1]]) -> Vec<f32> {
        self.raster.sample(map).into_iter().map(|v| v[0]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::average_face::AverageFace;
    use glam::Mat3;

    fn setup() -> (FaceTopology, Flattener, AverageFace) {
        let topo = FaceTopology::bundled().unwrap();
        let flat = Flattener::new(&topo);
        let avg = AverageFace::bundled(&topo).unwrap();
        (topo, flat, avg)
    }

    /// The frame in which photo pixels are canonical mm.
    const IDENTITY: FaceFrame = FaceFrame {
        rotation: Mat3::IDENTITY,
        scale: 1.0,
        translation: Vec3::ZERO,
    };

    #[test]
    fn a_smooth_lambda_field_round_trips_through_its_map() {
        let (_, flat, avg) = setup();
        // Two Gaussian bumps (nose, chin) as the data generator makes them.
        let bump = |p: Vec3, c: Vec3, s: f32| (-(p - c).length_squared() / (2.0 * s * s)).exp();
        let lambda: Vec<f32> = avg
            .refined
            .iter()
            .map(|&p| {
                let p = Vec3::from(p);
                1.0 + 0.6 * bump(p, Vec3::from(avg.base[4]), 15.0) - 0.3 * bump(p, Vec3::from(avg.base[152]), 20.0)
            })
            .collect();
        let back = flat.sample(&flat.flatten(&lambda));
        let err: Vec<f32> = lambda.iter().zip(&back).map(|(a, b)| (a - b).abs()).collect();
        let (mean, max) = (
            err.iter().sum::<f32>() / err.len() as f32,
            err.iter().copied().fold(0.0, f32::max),
        );
        eprintln!("λ round trip at {MAP_SIZE}²: mean {mean:.5}, max {max:.4}");
        assert!(mean < 0.002 && max < 0.03, "mean {mean}, max {max}");
        // Off the layout the map is zero.
        let map = flat.flatten(&lambda);
        assert!(map.iter().zip(flat.covered()).any(|(v, &c)| !c && v[0] == 0.0));
    }

    #[test]
    fn laplacian_maps_are_unit_directions_and_positive_magnitudes() {
        let (_, flat, avg) = setup();
        let (dir, mag) = flat.laplacian_maps(&avg.refined, &IDENTITY);
        let covered: Vec<usize> = (0..MAP_SIZE * MAP_SIZE).filter(|&k| flat.covered()[k]).collect();
        assert!(covered.len() > MAP_SIZE * MAP_SIZE / 3);
        for &k in &covered {
            let d = Vec3::from(dir[k]);
            assert!(
                (d.length() - 1.0).abs() < 1e-3 || mag[k][0] < 1e-6,
                "pixel {k}: |d| {}",
                d.length()
            );
            assert!(mag[k][0].is_finite() && mag[k][0] >= 0.0);
        }
        // The face is convex toward the camera where it is smooth: the mean
        // curvature normal on the forehead (151) and the cheeks (205, 425)
        // points away from the camera's side of the surface (+z in the
        // canonical frame, z into the photo). (Not tested at the nose tip:
        // its pixel is half a pixel from the nostrils' creases, which the
        // layout squeezes in beside it.)
        for v in [151, 205, 425] {
            let uv = flat.vtx2uv[v];
            let k = (uv[1] * MAP_SIZE as f32) as usize * MAP_SIZE + (uv[0] * MAP_SIZE as f32) as usize;
            assert!(dir[k][2] > 0.7, "vertex {v}: δ direction {:?}", dir[k]);
        }
        // Curvature is in 1/mm: a face's is of the order of 1/(a few cm).
        let mean = covered.iter().map(|&k| mag[k][0]).sum::<f32>() / covered.len() as f32;
        assert!((0.005..0.5).contains(&mean), "mean |δ| {mean} 1/mm");
    }

    #[test]
    fn sketch_maps_measure_the_displacement_from_the_average_face() {
        let (topo, flat, avg) = setup();
        let points = |dx: f32, dy: f32| -> Vec<SketchPoint> {
            view_curves(&topo.refined, View::Front)
                .iter()
                .flat_map(|(_, c)| c.vertices.clone())
                .map(|v| SketchPoint {
                    vtx: v,
                    at: [avg.refined[v][0] + dx, avg.refined[v][1] + dy],
                })
                .collect()
        };
        let (_, mag0) = flat.sketch_maps(View::Front, &points(0.0, 0.0), &avg.refined, &IDENTITY, &avg.refined);
        assert!(
            mag0.iter().all(|m| m[0].abs() < 1e-4),
            "the average face's own curves are no displacement"
        );
        let (dir, mag) = flat.sketch_maps(View::Front, &points(4.0, -3.0), &avg.refined, &IDENTITY, &avg.refined);
        let on: Vec<usize> = (0..mag.len()).filter(|&k| mag[k][0] > 0.0).collect();
        assert!(on.len() > 200, "curves cover {} pixels", on.len());
        for &k in &on {
            assert!((mag[k][0] - 5.0).abs() < 1e-3 && (dir[k][0] - 0.8).abs() < 1e-3 && (dir[k][1] + 0.6).abs() < 1e-3);
        }
        // Off the curves: nothing.
        assert!(on.len() < MAP_SIZE * MAP_SIZE / 4);
        // Side view: a profile pushed 2 mm forward (−z) reads 2 mm along −z.
        let side: Vec<SketchPoint> = view_curves(&topo.refined, View::Side)[0]
            .1
            .vertices
            .iter()
            .map(|&v| SketchPoint {
                vtx: v,
                at: [avg.refined[v][2] - 2.0, avg.refined[v][1]],
            })
            .collect();
        let (sdir, smag) = flat.sketch_maps(View::Side, &side, &avg.refined, &IDENTITY, &avg.refined);
        let k = (0..smag.len()).find(|&k| smag[k][0] > 0.0).unwrap();
        assert!((smag[k][0] - 2.0).abs() < 1e-3 && (sdir[k][0] + 1.0).abs() < 1e-3);
    }
}

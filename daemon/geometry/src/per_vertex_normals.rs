//! Unit vertex normals of a triangle mesh, libigl's `per_vertex_normals`
//! with area weighting.

/// `vtx2xyz: #V×3`, `tri2vtx: #F×3` → `#V×3` unit normals: the sum of the
/// incident triangles' `(p1 − p0) × (p2 − p0)` (so weighted by area),
/// normalized; zero for a vertex without a non-degenerate triangle. With the
/// face mesh's winding (counter-clockwise as seen in the photo, y down, z away
/// from the camera), a face seen from the front has normals with z < 0.
pub fn per_vertex_normals(vtx2xyz: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![[0.0f64; 3]; vtx2xyz.len()];
    for tri in tri2vtx {
        let p = tri.map(|v| vtx2xyz[v].map(f64::from));
        let (a, b) = (sub(p[1], p[0]), sub(p[2], p[0]));
        let n = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        for &v in tri {
            for k in 0..3 {
                acc[v][k] += n[k];
            }
        }
    }
    acc.iter()
        .map(|n| {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len > 0.0 && len.is_finite() {
                n.map(|c| (c / len) as f32)
            } else {
                [0.0; 3]
            }
        })
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tetrahedron_corner_averages_its_faces_and_a_photo_facing_triangle_points_at_the_camera() {
        // Counter-clockwise as seen with y down: normal towards −z.
        let n = per_vertex_normals(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], &[[0, 1, 2]]);
        assert_eq!(n, vec![[0.0, 0.0, -1.0]; 3]);
        // A unit corner: three right triangles around the origin, outward.
        let v = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [9.0, 9.0, 9.0],
        ];
        let t = [[0, 2, 1], [0, 1, 3], [0, 3, 2]];
        let n = per_vertex_normals(&v, &t);
        let s = -1.0 / 3f32.sqrt();
        for k in 0..3 {
            assert!((n[0][k] - s).abs() < 1e-6, "{:?}", n[0]);
        }
        assert_eq!(n[4], [0.0; 3]);
    }
}

//! Wavefront OBJ of a caricature mesh, with texture coordinates.

use std::fmt::Write;

/// The mesh `vtx2xyz: #V×3` (photo pixels: x right, y down, z away from the
/// camera), `vtx2uv: #V×2` (u right, v down) and `tri2vtx: #F×3` as OBJ
/// text. Positions are turned 180° about x into OBJ's y-up, z-toward-viewer
/// frame (a rotation, so the triangles stay counter-clockwise seen from the
/// front); texture v is flipped for OBJ's bottom-left origin.
pub fn obj(vtx2xyz: &[[f32; 3]], vtx2uv: &[[f32; 2]], tri2vtx: &[[usize; 3]]) -> String {
    let mut s = String::with_capacity(vtx2xyz.len() * 60 + tri2vtx.len() * 30);
    s += "# caricshop caricature mesh: photo pixels, turned 180° about x (y up, z toward the viewer)\n";
    for p in vtx2xyz {
        let _ = writeln!(s, "v {} {} {}", p[0], -p[1], -p[2]);
    }
    for t in vtx2uv {
        let _ = writeln!(s, "vt {} {}", t[0], 1.0 - t[1]);
    }
    for f in tri2vtx {
        let [a, b, c] = f.map(|v| v + 1);
        let _ = writeln!(s, "f {a}/{a} {b}/{b} {c}/{c}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_one_based_faces_and_flips_to_y_up() {
        let text = obj(
            &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]],
            &[[0.0, 0.0], [1.0, 0.25], [0.5, 1.0]],
            &[[0, 1, 2]],
        );
        assert!(text.contains("\nv 1 -2 -3\n"));
        assert!(text.contains("\nvt 1 0.75\n"));
        assert!(text.ends_with("f 1/1 2/2 3/3\n"));
    }
}

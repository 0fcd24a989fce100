//! A synthetic portrait for reShading's tests and bench: a face-like relief
//! (head, nose, cheekbones) lit by [`light`], its nose doubled in n_c.

use caric_imaging::Plane;
use caric_imaging::sh_lighting::ShLight;

/// The synthetic inputs of reShading, `w×h`, the face `fw` wide and `1.25 fw` tall.
pub struct Scene {
    pub photo: Plane<[f32; 3]>,
    pub region: Plane<bool>,
    pub n: Plane<[f32; 3]>,
    pub n_c: Plane<[f32; 3]>,
    pub face: Plane<bool>,
}

pub fn normalize(v: [f32; 3]) -> [f32; 3] {
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / len)
}

/// The photo's lighting: from the upper left, ambient 0.25.
pub fn light() -> ShLight {
    ShLight::directional(normalize([-0.6, -0.3, -0.74]), 0.8, 0.25)
}

pub fn scene(w: usize, h: usize, fw: f32) -> Scene {
    let (cx, cy, fh) = (w as f32 / 2.0, h as f32 / 2.0, 1.25 * fw);
    // Depth (z into the photo) of a head with a nose of height `nose`·fw and cheekbones.
    let depth = |x: f32, y: f32, nose: f32| {
        let (u, v) = ((x - cx) / fw, (y - cy) / fh);
        let e = 1.0 - (u / 0.5).powi(2) - (v / 0.5).powi(2);
        let g = |ux: f32, vy: f32, sx: f32, sy: f32| (-((u - ux) / sx).powi(2) - ((v - vy) / sy).powi(2)).exp();
        (e > 0.1).then(|| {
            -fw * (0.3 * e.sqrt()
                + nose * g(0.0, 0.05, 0.06, 0.16)
                + 0.04 * (g(-0.2, 0.1, 0.1, 0.1) + g(0.2, 0.1, 0.1, 0.1)))
        })
    };
    let normals = |nose: f32| {
        Plane::from_vec(
            w,
            h,
            (0..w * h)
                .map(|p| {
                    let (x, y) = ((p % w) as f32 + 0.5, (p / w) as f32 + 0.5);
                    match (
                        depth(x - 0.5, y, nose),
                        depth(x + 0.5, y, nose),
                        depth(x, y - 0.5, nose),
                        depth(x, y + 0.5, nose),
                    ) {
                        (Some(l), Some(r), Some(u), Some(d)) => normalize([r - l, d - u, -1.0]),
                        _ => [0.0; 3],
                    }
                })
                .collect::<Vec<_>>(),
        )
    };
    let (n, n_c) = (normals(0.1), normals(0.2));
    let face = n.map(|v| v[2] < 0.0);
    let light = light();
    let photo = Plane::from_vec(
        w,
        h,
        (0..w * h)
            .map(|p| {
                if face.data[p] {
                    [200.0, 150.0, 120.0].map(|c| c * light.shading(n.data[p]))
                } else {
                    [90.0; 3]
                }
            })
            .collect(),
    );
    let region = Plane::from_vec(
        w,
        h,
        (0..w * h)
            .map(|p| {
                let (u, v) = (((p % w) as f32 - cx) / fw, ((p / w) as f32 - cy) / fh);
                face.data[p] && v > -0.1 && v < 0.3 && u.abs() < 0.35
            })
            .collect(),
    );
    Scene {
        photo,
        region,
        n,
        n_c,
        face,
    }
}

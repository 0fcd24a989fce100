//! Refinement (§6.2) on the real photos in `tests/fixtures/`: the bundled
//! mouth templates are what their generator makes from those photos, one
//! fills a mouth opened on a fitted face (inside only, the template's teeth
//! at their size, dark below), a closed mouth is left alone, and sketch-based ear editing
//! moves the traced outline onto the redrawn one and nothing far away.
//!
//! `CARIC_WRITE_MOUTH_TEMPLATES=1 cargo test --release -p caric-tests --test
//! refinement generated` rewrites `models/mouth/` from the fixture photos.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use caric_imaging::{PhotoLimits, Plane, luma, polygon_mask, read_photo};
use caric_stages::refinement::{
    CLOSED_RATIO, MouthFill, MouthTemplate, OPENED_RATIO, Refinement, RefinementError, ear_edit, inner_lips,
    mouth_fill, opening_ratio,
};
use caric_stages::{CurveName, FaceTopology, ShapeRec, ShapeRecOptions};
use caric_testkit::fixtures::fixture;
use serde_json::json;

fn photo(name: &str) -> Plane<[f32; 3]> {
    Plane::from_rgb(&read_photo(&fixture(name), PhotoLimits::default()).unwrap())
}

/// The inner-lip loop (`LipsInner` order, px) of face `face` fitted on the
/// fixture `name`, and the photo.
fn fitted_lips(sr: &mut ShapeRec, name: &str, face: usize) -> (Vec<[f32; 2]>, Plane<[f32; 3]>) {
    let rgb = read_photo(&fixture(name), PhotoLimits::default()).unwrap();
    let fit = sr.run(&rgb).unwrap().remove(face);
    (inner_lips(sr.topology(), &fit.mesh.vtx2xyz), Plane::from_rgb(&rgb))
}

/// The templates' sources: id, menu name, fixture photo, face index,
/// licence (see `tests/fixtures/PROVENANCE.md`). Of the public-domain
/// fixtures, these are the open mouths (biden.jpg's is closed; obama3.jpg,
/// the same sitting, only parted).
const SOURCES: [(&str, &str, &str, usize, &str); 3] = [
    (
        "obama",
        "Broad smile, upper teeth",
        "obama.jpg",
        0,
        "public domain (US government work)",
    ),
    (
        "obama3",
        "Lips parted, teeth just showing",
        "obama3.jpg",
        0,
        "public domain (US government work)",
    ),
    (
        "astronaut",
        "Smile, upper teeth (small, 59×30 px)",
        "astronaut.png",
        0,
        "public domain (NASA photograph)",
    ),
];

fn generate() -> Vec<MouthTemplate> {
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    SOURCES
        .iter()
        .map(|&(id, name, file, face, _)| {
            let (lips, img) = fitted_lips(&mut sr, file, face);
            MouthTemplate::cut(id.into(), name.into(), &img, &lips).unwrap()
        })
        .collect()
}

/// Writes the PNGs and `templates.json` (one line per contour, so that a
/// diff shows which template changed).
fn write_templates(dir: &Path, templates: &[MouthTemplate]) {
    let entries: Vec<String> = templates
        .iter()
        .zip(SOURCES)
        .map(|(t, (id, _, file, face, licence))| {
            let png = format!("{id}.png");
            t.image.to_rgb().save(dir.join(&png)).unwrap();
            let contour: Vec<[f64; 2]> = t
                .contour
                .iter()
                .map(|p| p.map(|c| (f64::from(c) * 100.0).round() / 100.0))
                .collect();
            let field = |k: &str, v: serde_json::Value| format!("      \"{k}\": {v}");
            [
                field("id", json!(t.id)),
                field("name", json!(t.name)),
                field("image", json!(png)),
                field("size", json!([t.image.width, t.image.height])),
                field("source", json!(format!("tests/fixtures/{file}"))),
                field("face", json!(face)),
                field("licence", json!(licence)),
                field("contour", json!(contour)),
            ]
            .join(",\n")
        })
        .map(|e| format!("    {{\n{e}\n    }}"))
        .collect();
    let text = format!(
        "{{\n  \"made_by\": \"tests/refinement.rs, generated_templates_match_the_bundled_ones\",\n  \"templates\": [\n{}\n  ]\n}}\n",
        entries.join(",\n")
    );
    std::fs::write(dir.join("templates.json"), text).unwrap();
}

#[test]
fn generated_templates_match_the_bundled_ones() {
    let made = generate();
    if std::env::var_os("CARIC_WRITE_MOUTH_TEMPLATES").is_some() {
        write_templates(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/mouth"),
            &made,
        );
    }
    let bundled = MouthTemplate::bundled();
    assert_eq!(bundled.len(), made.len());
    for (b, m) in bundled.iter().zip(&made) {
        assert_eq!(b.id, m.id);
        // Regenerating gives the same cut (ONNX Runtime's last digits may
        // differ on another CPU, hence a tolerance on the contour).
        assert_eq!(
            (b.image.width, b.image.height),
            (m.image.width, m.image.height),
            "{}",
            b.id
        );
        let worst = b
            .contour
            .iter()
            .zip(&m.contour)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f32::max);
        assert!(worst < 0.1, "{}: contour moved by {worst} px", b.id);
        let diff = b
            .image
            .data
            .iter()
            .zip(&m.image.data)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0, f32::max);
        assert!(diff <= 0.5, "{}: image differs by {diff}", b.id);
    }
}

#[test]
fn bundled_templates_load_with_one_contour_point_per_lips_inner_vertex() {
    let lips_inner = FaceTopology::bundled()
        .unwrap()
        .refined
        .curve(CurveName::LipsInner)
        .vertices
        .len();
    let bundled = MouthTemplate::bundled();
    assert!((3..=6).contains(&bundled.len()), "{}", bundled.len());
    let mut ids: Vec<&str> = bundled.iter().map(|t| t.id.as_str()).collect();
    ids.dedup();
    assert_eq!(ids.len(), bundled.len(), "ids repeat");
    for t in &bundled {
        assert_eq!(t.contour.len(), lips_inner, "{}", t.id);
        // An open mouth, inside the image with a margin all round.
        let inside = polygon_mask(t.image.width, t.image.height, &t.contour)
            .data
            .iter()
            .filter(|&&v| v)
            .count();
        assert!(inside > 100, "{}: only {inside} pixels inside the contour", t.id);
        let (w, h) = (t.image.width as f32, t.image.height as f32);
        assert!(
            t.contour
                .iter()
                .all(|p| p[0] > 2.0 && p[1] > 2.0 && p[0] < w - 2.0 && p[1] < h - 2.0),
            "{}",
            t.id
        );
    }
}

/// Mean colour of `image` over `mask` (same size).
fn mean_over(image: &Plane<[f32; 3]>, mask: &Plane<bool>) -> [f32; 3] {
    let (mut sum, mut n) = ([0.0f64; 3], 0.0f64);
    for (p, _) in image.data.iter().zip(&mask.data).filter(|(_, m)| **m) {
        for k in 0..3 {
            sum[k] += f64::from(p[k]);
        }
        n += 1.0;
    }
    assert!(n > 0.0);
    sum.map(|s| (s / n) as f32)
}

/// `points: #P×2` stretched vertically by `factor` about their centroid.
fn stretched(points: &[[f32; 2]], factor: f32) -> Vec<[f32; 2]> {
    let cy = points.iter().map(|p| p[1]).sum::<f32>() / points.len() as f32;
    points.iter().map(|p| [p[0], cy + factor * (p[1] - cy)]).collect()
}

/// How far (px) the bright (luma > `threshold`) run of `image`'s column `x`
/// reaches down from row `y0` to `y1`: the teeth hanging there.
fn bright_run(image: &Plane<[f32; 3]>, x: usize, y0: usize, y1: usize, threshold: f32) -> usize {
    (y0..y1)
        .rposition(|y| luma(*image.get(x, y)) > threshold)
        .map_or(0, |k| k + 1)
}

fn width(l: &[[f32; 2]]) -> f32 {
    let (lo, hi) = l.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p[0]), hi.max(p[0]))
    });
    hi - lo
}

/// The indices of the lower lip's points in a `LipsInner` loop: the
/// template's loop (the same vertices in the same order) below the line
/// through its corners.
fn lower_lip(template: &MouthTemplate) -> Vec<usize> {
    let t = &template.contour;
    let (a, b) = {
        let pairs = (0..t.len()).flat_map(|i| (i + 1..t.len()).map(move |j| (i, j)));
        let d = |(i, j): (usize, usize)| (t[i][0] - t[j][0]).hypot(t[i][1] - t[j][1]);
        pairs.max_by(|&p, &q| d(p).total_cmp(&d(q))).unwrap()
    };
    let mean_y = |ks: &[usize]| ks.iter().map(|&k| t[k][1]).sum::<f32>() / ks.len() as f32;
    let (inner, outer): (Vec<usize>, Vec<usize>) = (0..t.len())
        .filter(|&k| k != a && k != b)
        .partition(|&k| k > a && k < b);
    if mean_y(&inner) > mean_y(&outer) { inner } else { outer }
}

/// `lips: #N×2` (`LipsInner` order) with the lower lip dropped into an oval
/// `height` times the mouth's width tall at its middle, as a jaw drops it.
fn dropped(lips: &[[f32; 2]], template: &MouthTemplate, height: f32) -> Vec<[f32; 2]> {
    let lower = lower_lip(template);
    let x0 = lips.iter().map(|p| p[0]).fold(f32::INFINITY, f32::min);
    let w = width(lips);
    lips.iter()
        .enumerate()
        .map(|(k, p)| {
            let s = (2.0 * (p[0] - x0) / w - 1.0).clamp(-1.0, 1.0);
            let drop = if lower.contains(&k) {
                height * w * (1.0 - s * s).sqrt()
            } else {
                0.0
            };
            [p[0], p[1] + drop]
        })
        .collect()
}

#[test]
fn a_mouth_opened_on_a_fitted_face_gets_the_templates_teeth_at_their_size_and_a_dark_inside() {
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    // biden.jpg's closed mouth, opened to half its width as M_c's would
    // be by a jaw dropped far; another person's template.
    let (lips, img) = fitted_lips(&mut sr, "biden.jpg", 0);
    let template = MouthTemplate::bundled().into_iter().find(|t| t.id == "obama").unwrap();
    let opened = dropped(&lips, &template, 0.5);
    let out = mouth_fill(&img, &opened, &template, None).unwrap();
    assert_eq!((out.width, out.height), (img.width, img.height));
    let inside = polygon_mask(img.width, img.height, &opened);
    for (k, (o, i)) in out.data.iter().zip(&img.data).enumerate() {
        if !inside.data[k] {
            assert_eq!(
                o,
                i,
                "pixel ({}, {}) outside the opening changed",
                k % img.width,
                k / img.width
            );
        }
    }
    // Down the middle: the teeth as tall as the template's, scaled by the
    // mouths' widths (not stretched to the opening), then dark.
    let column = |l: &[[f32; 2]]| -> (f32, f32) {
        let x = l.iter().map(|p| p[0]).sum::<f32>() / l.len() as f32;
        let ys: Vec<f32> = l.iter().filter(|p| (p[0] - x).abs() < 2.0).map(|p| p[1]).collect();
        (x, ys.iter().copied().fold(f32::INFINITY, f32::min))
    };
    let (tx, ttop) = column(&template.contour);
    let (ox, otop) = column(&opened);
    let (lo, hi) = opened.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    let scale = width(&opened) / width(&template.contour);
    let own = bright_run(
        &template.image,
        tx as usize,
        ttop as usize,
        template.image.height,
        170.0,
    ) as f32
        * scale;
    let got = bright_run(&out, ox as usize, otop as usize, hi as usize, 170.0) as f32;
    println!(
        "teeth down the middle: {got} px, the template's scaled {own:.1} px; opening {:.0} px",
        hi - lo
    );
    assert!(
        own > 3.0 && (got - own).abs() <= 0.3 * own + 2.0,
        "teeth {got} px, template's {own:.1}"
    );
    assert!(got < 0.5 * (hi - lo), "teeth {got} px of a {} px opening", hi - lo);
    // Below the teeth, the inside is darker than the lips around it.
    let lips_luma = luma(mean_over(&img, &inside));
    let low: Vec<f32> = ((otop + got + 0.3 * (hi - otop - got)) as usize..(hi - 0.15 * (hi - lo)) as usize)
        .map(|y| luma(*out.get(ox as usize, y)))
        .collect();
    let dark = low.iter().sum::<f32>() / low.len() as f32;
    assert!(
        !low.is_empty() && dark < 0.5 * lips_luma,
        "inside {dark}, the lips {lips_luma}"
    );
}

#[test]
fn a_closed_mouth_is_left_unchanged() {
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let (lips, img) = fitted_lips(&mut sr, "obama.jpg", 0);
    for template in MouthTemplate::bundled() {
        assert_eq!(
            mouth_fill(&img, &stretched(&lips, 0.0), &template, None).unwrap(),
            img,
            "{}",
            template.id
        );
    }
}

#[test]
fn auto_fills_only_a_mouth_the_caricature_opened_where_the_photo_has_it_closed() {
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let template = MouthTemplate::bundled().remove(0);
    let loop_ = sr.topology().refined.curve(CurveName::LipsInner).vertices.clone();
    // `shift`: M_c moved right by that many photo widths. What a client is
    // told (`mouth_template`) is what the picture gets.
    let mut fill_shifted = |name: &str, height: f32, mouth: MouthFill, shift: f32| -> (bool, f32, f32) {
        let rgb = read_photo(&fixture(name), PhotoLimits::default()).unwrap();
        let fit = sr.run(&rgb).unwrap().remove(0);
        let photo = &fit.mesh.vtx2xyz;
        let lips = inner_lips(sr.topology(), photo);
        let mut mc = photo.clone();
        for (&v, p) in loop_.iter().zip(dropped(&lips, &template, height)) {
            mc[v][1] = p[1];
        }
        for p in &mut mc {
            p[0] += shift * rgb.width() as f32;
        }
        let img = Plane::from_rgb(&rgb);
        let refinement = Refinement { mouth, ear: None };
        let out = refinement.apply(&img, sr.topology(), photo, &mc).unwrap();
        let out = out.unwrap_or_else(|| img.clone());
        let told = refinement
            .mouth_template(sr.topology(), photo, &mc, img.size())
            .is_some();
        assert_eq!(told, out != img, "{name}: told {told}, filled {}", out != img);
        (
            out != img,
            opening_ratio(&lips),
            opening_ratio(&inner_lips(sr.topology(), &mc)),
        )
    };
    // An opened mouth outside the photo is not filled, nor said to be.
    assert!(!fill_shifted("biden.jpg", 0.4, MouthFill::Auto, 1.5).0);
    let mut fill = |name: &str, height: f32, mouth: MouthFill| fill_shifted(name, height, mouth, 0.0);
    // biden.jpg's closed mouth, opened: filled; barely opened, or opened
    // with the fill off: not.
    let (filled, photo, mc) = fill("biden.jpg", 0.4, MouthFill::Auto);
    println!("biden.jpg: opening ratio {photo:.3} in the photo, {mc:.3} opened");
    assert!(filled && photo < CLOSED_RATIO && mc >= OPENED_RATIO);
    let (filled, _, mc) = fill("biden.jpg", 0.05, MouthFill::Auto);
    assert!(
        !filled && mc < OPENED_RATIO,
        "a mouth barely parted (ratio {mc:.3}) was filled"
    );
    assert!(!fill("biden.jpg", 0.4, MouthFill::Off).0);
    // obama.jpg smiles with his teeth: opened further, they stay his own.
    let (filled, photo, _) = fill("obama.jpg", 0.4, MouthFill::Auto);
    assert!(
        !filled && photo >= CLOSED_RATIO,
        "an open mouth (ratio {photo:.3}) was filled"
    );
    assert!(fill("obama.jpg", 0.4, MouthFill::Template(Arc::new(template.clone()))).0);
}

#[test]
fn an_ear_redrawn_on_a_photo_moves_only_its_surroundings() {
    let img = photo("obama.jpg");
    // The outline of his right ear (the photo's left, by the face's
    // silhouette at x ≈ 373) along its outer rim, roughly, as a user
    // would trace it, and the same outline 10 px farther out.
    let traced: Vec<[f32; 2]> = (0..12)
        .map(|k| (std::f32::consts::PI * (0.5 + k as f32 / 11.0)).sin_cos())
        .map(|(s, c)| [362.0 + 30.0 * c, 246.0 + 50.0 * s])
        .collect();
    let redrawn: Vec<[f32; 2]> = traced.iter().map(|p| [p[0] - 10.0, p[1]]).collect();
    let same = ear_edit(&img, &traced, &traced).unwrap();
    let worst = same
        .data
        .iter()
        .zip(&img.data)
        .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
        .fold(0.0, f32::max);
    assert!(worst < 0.5, "redrawing the traced outline changed a pixel by {worst}");
    let out = ear_edit(&img, &traced, &redrawn).unwrap();
    let changed = |x: usize, y: usize| out.get(x, y) != img.get(x, y);
    let moved = (221..271).filter(|&y| changed(328, y)).count();
    assert!(moved > 40, "only {moved} of 50 pixels beside the outline changed");
    assert!(
        !changed(600, 246) && !changed(362, 100) && !changed(362, 450),
        "far pixels moved"
    );
    assert_eq!(
        ear_edit(&img, &traced, &[[0.0, 0.0], [1e9, 0.0]]).unwrap_err(),
        RefinementError::OutsideImage {
            what: "redrawn",
            k: 1,
            width: img.width,
            height: img.height
        }
    );
}

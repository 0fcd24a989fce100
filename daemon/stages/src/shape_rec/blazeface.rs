//! Decoding BlazeFace (MediaPipe's short-range face detector): SSD anchors,
//! box and keypoint regression, score threshold, weighted non-maximum
//! suppression. All coordinates are in input pixels. The detector is fully
//! convolutional: trained on 128×128 (the whole photo letterboxed), it takes
//! any input whose sides are multiples of [`STRIDE`].

/// Input side the detector was trained on.
pub const INPUT_SIZE: usize = 128;
/// The detector's total stride: input sides must be multiples of it.
pub const STRIDE: usize = 16;
/// Number of anchors at 128×128: 16×16 cells × 2 at stride 8, 8×8 cells × 6
/// at stride 16.
pub const NUM_ANCHORS: usize = 896;
/// Numbers per anchor: box (x, y, w, h) then 6 keypoints (x, y).
pub const NUM_COORDS: usize = 16;
/// The six keypoints, in the model's order.
pub const RIGHT_EYE: usize = 0;
pub const LEFT_EYE: usize = 1;

/// A face found by the detector.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Probability that the box holds a face, in [0, 1].
    pub score: f32,
    /// `[x_min, y_min, x_max, y_max]`.
    pub bbox: [f32; 4],
    /// Right eye, left eye, nose tip, mouth, right ear tragion, left ear
    /// tragion (the subject's own sides), each `[x, y]`.
    pub keypoints: [[f32; 2]; 6],
}

impl Detection {
    pub fn area(&self) -> f32 {
        (self.bbox[2] - self.bbox[0]).max(0.0) * (self.bbox[3] - self.bbox[1]).max(0.0)
    }
}

/// Anchor centres `#A×2` in input pixels for a `height×width` input, in the
/// model's output order: SSD anchors for strides 8, 16, 16, 16 (layers with
/// equal strides share cells), two anchors per layer and cell, fixed unit
/// size, at cell centres. At 128×128, A = [`NUM_ANCHORS`].
pub fn anchors(height: usize, width: usize) -> Vec<[f32; 2]> {
    let strides = [8usize, 16, 16, 16];
    let mut out = Vec::new();
    let mut layer = 0;
    while layer < strides.len() {
        let stride = strides[layer];
        let mut per_cell = 0;
        while layer < strides.len() && strides[layer] == stride {
            per_cell += 2;
            layer += 1;
        }
        for y in 0..height.div_ceil(stride) {
            for x in 0..width.div_ceil(stride) {
                let c = [(x as f32 + 0.5) * stride as f32, (y as f32 + 0.5) * stride as f32];
                out.extend(std::iter::repeat_n(c, per_cell));
            }
        }
    }
    out
}

/// Decodes raw outputs (`regressors: #A×16`, `logits: #A`) into the
/// detections whose score reaches `min_score`, before suppression.
pub fn decode(regressors: &[f32], logits: &[f32], anchors: &[[f32; 2]], min_score: f32) -> Vec<Detection> {
    let mut out = Vec::new();
    for (i, a) in anchors.iter().enumerate() {
        // MediaPipe clips logits to ±100 before the sigmoid.
        let score = sigmoid(logits[i].clamp(-100.0, 100.0));
        if score < min_score {
            continue;
        }
        let r = &regressors[i * NUM_COORDS..(i + 1) * NUM_COORDS];
        let (cx, cy) = (r[0] + a[0], r[1] + a[1]);
        let (w, h) = (r[2], r[3]);
        if !(cx.is_finite() && cy.is_finite() && w > 0.0 && h > 0.0) {
            continue;
        }
        let keypoints = std::array::from_fn(|k| [r[4 + 2 * k] + a[0], r[5 + 2 * k] + a[1]]);
        out.push(Detection {
            score,
            bbox: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
            keypoints,
        });
    }
    out
}

/// Weighted non-maximum suppression: repeatedly take the best remaining
/// detection, gather every remaining one overlapping it by more than
/// `min_iou` (itself included), and replace the group by its score-weighted
/// mean box and keypoints, keeping the best score. Result sorted by score.
pub fn weighted_nms(mut dets: Vec<Detection>, min_iou: f32) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() {
        let best = dets[0].clone();
        let (group, rest): (Vec<Detection>, Vec<Detection>) = dets
            .into_iter()
            .partition(|d| iou(&best.bbox, &d.bbox) > min_iou || d == &best);
        dets = rest;
        let total: f32 = group.iter().map(|d| d.score).sum();
        let mut merged = Detection {
            score: best.score,
            bbox: [0.0; 4],
            keypoints: [[0.0; 2]; 6],
        };
        for d in &group {
            let w = d.score / total;
            for k in 0..4 {
                merged.bbox[k] += w * d.bbox[k];
            }
            for k in 0..6 {
                merged.keypoints[k][0] += w * d.keypoints[k][0];
                merged.keypoints[k][1] += w * d.keypoints[k][1];
            }
        }
        out.push(merged);
    }
    out
}

/// Whether boxes `a` and `b` are one face: overlapping by more than
/// `min_iou`, or one lying mostly (more than half its area) inside the other,
/// as a part of a face that a finer pyramid level fires on lies in the box a
/// coarser level saw whole; one face's box does not hold most of another's.
pub fn overlapping(a: &[f32; 4], b: &[f32; 4], min_iou: f32) -> bool {
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    iou(a, b) > min_iou || intersection(a, b) > 0.5 * area(a).min(area(b))
}

fn intersection(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    (a[2].min(b[2]) - a[0].max(b[0])).max(0.0) * (a[3].min(b[3]) - a[1].max(b[1])).max(0.0)
}

/// Intersection over union of two `[x_min, y_min, x_max, y_max]` boxes.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let inter = intersection(a, b);
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_tile_two_grids_in_output_order() {
        let a = anchors(128, 128);
        assert_eq!(a.len(), NUM_ANCHORS);
        // Stride 8: 16×16 cells, two anchors each.
        assert_eq!(a[0], [4.0, 4.0]);
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2], [12.0, 4.0]);
        assert_eq!(a[511], [124.0, 124.0]);
        // Stride 16: 8×8 cells, six anchors each.
        assert_eq!(a[512], [8.0, 8.0]);
        assert_eq!(a[517], a[512]);
        assert_eq!(a[518], [24.0, 8.0]);
        assert_eq!(a[895], [120.0, 120.0]);
        // A wider input has more cells per row, rows first.
        let wide = anchors(32, 48);
        assert_eq!(wide.len(), 4 * 6 * 2 + 2 * 3 * 6);
        assert_eq!(wide[2 * 6], [4.0, 12.0]);
        assert_eq!(wide[48 + 6 * 3], [8.0, 24.0]);
    }

    #[test]
    fn decodes_a_known_box_relative_to_its_anchor() {
        let a = anchors(128, 128);
        let mut reg = vec![0.0f32; NUM_ANCHORS * NUM_COORDS];
        let mut logit = vec![-10.0f32; NUM_ANCHORS];
        // Anchor 600 (stride 16): centre shifted by (+6.4, −12.8) input pixels, box 32×64.
        let i = 600;
        reg[i * 16..i * 16 + 6].copy_from_slice(&[6.4, -12.8, 32.0, 64.0, -3.2, 0.0]);
        logit[i] = 2.0;
        let dets = decode(&reg, &logit, &a, 0.5);
        assert_eq!(dets.len(), 1);
        let d = &dets[0];
        let (cx, cy) = (a[i][0] + 6.4, a[i][1] - 12.8);
        let expect = [cx - 16.0, cy - 32.0, cx + 16.0, cy + 32.0];
        for k in 0..4 {
            assert!((d.bbox[k] - expect[k]).abs() < 1e-4, "{:?} vs {expect:?}", d.bbox);
        }
        assert!((d.keypoints[0][0] - (a[i][0] - 3.2)).abs() < 1e-4);
        assert!((d.score - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6);
        // A logit just under the threshold is dropped.
        logit[i] = -0.01;
        assert!(decode(&reg, &logit, &a, 0.5).is_empty());
    }

    fn det(score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            score,
            bbox,
            keypoints: [[bbox[0], bbox[1]]; 6],
        }
    }

    #[test]
    fn weighted_nms_merges_overlaps_and_keeps_separate_faces() {
        let dets = vec![
            det(0.6, [0.12, 0.1, 0.32, 0.3]),
            det(0.9, [0.1, 0.1, 0.3, 0.3]),
            det(0.8, [0.6, 0.6, 0.8, 0.8]),
            det(0.3, [0.14, 0.1, 0.34, 0.3]),
        ];
        let out = weighted_nms(dets, 0.3);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].score, 0.9);
        // x_min is the score-weighted mean (0.9·0.10 + 0.6·0.12 + 0.3·0.14) / 1.8.
        let x0 = (0.9 * 0.10 + 0.6 * 0.12 + 0.3 * 0.14) / 1.8;
        assert!((out[0].bbox[0] - x0).abs() < 1e-6);
        assert!((out[0].keypoints[0][0] - x0).abs() < 1e-6);
        assert_eq!(out[1].bbox, [0.6, 0.6, 0.8, 0.8]);
        assert!((iou(&[0.0, 0.0, 1.0, 1.0], &[0.5, 0.0, 1.5, 1.0]) - 1.0 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn a_box_mostly_inside_another_is_the_same_face_and_a_neighbour_is_not() {
        let (eye, face, neighbour) = (
            [30.0, 30.0, 50.0, 50.0],
            [0.0, 0.0, 100.0, 100.0],
            [90.0, 0.0, 190.0, 100.0],
        );
        assert!(overlapping(&eye, &face, 0.3) && overlapping(&face, &eye, 0.3));
        assert!(!overlapping(&face, &neighbour, 0.3));
        assert!(overlapping(&face, &[10.0, 0.0, 110.0, 100.0], 0.3));
    }
}

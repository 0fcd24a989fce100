//! Minimum s–t cut of a 4-connected pixel grid by Boykov–Kolmogorov max-flow
//! (search trees grown from both terminals, augment, adopt orphans; Boykov
//! and Kolmogorov 2004, with the timestamp/distance heuristic of their code).

use std::collections::VecDeque;

use crate::Plane;

/// The minimum cut: its value and the pixels on the source's side.
#[derive(Debug, Clone, PartialEq)]
pub struct GridCut {
    /// The maximum flow, equal to the capacity of the cut.
    pub flow: f64,
    /// `Plane<bool>` W×H: reachable from the source in the residual graph
    /// (the smallest source side of a minimum cut).
    pub source_side: Plane<bool>,
}

/// Why a grid could not be cut.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphCutError {
    #[error("{plane} is {got_width}×{got_height}, but the grid is {width}×{height}")]
    SizeMismatch {
        plane: &'static str,
        got_width: usize,
        got_height: usize,
        width: usize,
        height: usize,
    },
    #[error("{plane} at pixel ({x}, {y}) is {value}: capacities must be ≥ 0 (and finite between pixels)")]
    BadCapacity {
        plane: &'static str,
        x: usize,
        y: usize,
        value: f32,
    },
    #[error("pixel ({x}, {y}) is tied to both terminals with infinite capacity")]
    TiedToBoth { x: usize, y: usize },
}

/// Minimum cut of the W×H grid with terminal capacities `source`, `sink`
/// (`Plane<f32>` W×H, ≥ 0, `f32::INFINITY` to force a pixel onto that side)
/// and symmetric n-link capacities `right` (pixel (x, y) – (x+1, y); the last
/// column is unused) and `down` ((x, y) – (x, y+1); the last row unused),
/// finite and ≥ 0.
pub fn grid_cut(
    source: &Plane<f32>,
    sink: &Plane<f32>,
    right: &Plane<f32>,
    down: &Plane<f32>,
) -> Result<GridCut, GraphCutError> {
    let (w, h) = source.size();
    let sizes = [("sink", sink.size()), ("right", right.size()), ("down", down.size())];
    if let Some((plane, (got_width, got_height))) = sizes.into_iter().find(|&(_, got)| got != (w, h)) {
        return Err(GraphCutError::SizeMismatch {
            plane,
            got_width,
            got_height,
            width: w,
            height: h,
        });
    }
    for (plane, p, finite) in [
        ("source", source, false),
        ("sink", sink, false),
        ("right", right, true),
        ("down", down, true),
    ] {
        if let Some(i) = p
            .data
            .iter()
            .position(|&c| c.is_nan() || c < 0.0 || (finite && c.is_infinite()))
        {
            return Err(GraphCutError::BadCapacity {
                plane,
                x: i % w,
                y: i / w,
                value: p.data[i],
            });
        }
    }
    if let Some(i) = (0..w * h).find(|&i| source.data[i].is_infinite() && sink.data[i].is_infinite()) {
        return Err(GraphCutError::TiedToBoth { x: i % w, y: i / w });
    }
    let mut bk = Bk::new(source, sink, right, down);
    bk.max_flow();
    let s = w + 2;
    let source_side = (0..w * h)
        .map(|i| bk.tree[(i / w + 1) * s + i % w + 1] == SOURCE)
        .collect();
    Ok(GridCut {
        flow: bk.flow,
        source_side: Plane::from_vec(w, h, source_side),
    })
}

// Trees.
const FREE: u8 = 0;
const SOURCE: u8 = 1;
const SINK: u8 = 2;

// Parents: a direction 0..4 (+x, +y, −x, −y; the opposite is `d ^ 2`), or:
const TERMINAL: u8 = 4;
const ORPHAN: u8 = 5;
const NONE: u8 = 6;

/// The solver's state on the grid padded by a ring of isolated nodes (all
/// capacities 0, never in a tree), so that no neighbour lookup leaves it.
struct Bk {
    /// Padded width.
    stride: usize,
    /// Residual capacity of the arc from each node in each direction.
    cap: Vec<[f32; 4]>,
    /// Residual terminal capacity: > 0 from the source, < 0 to the sink.
    tr: Vec<f32>,
    tree: Vec<u8>,
    parent: Vec<u8>,
    /// When `dist` was last known correct (the augmentation count).
    ts: Vec<u32>,
    /// Nodes from the node to its tree's terminal, valid at time `ts`.
    dist: Vec<u32>,
    queued: Vec<bool>,
    active: VecDeque<u32>,
    orphans: VecDeque<u32>,
    time: u32,
    flow: f64,
}

impl Bk {
    fn new(source: &Plane<f32>, sink: &Plane<f32>, right: &Plane<f32>, down: &Plane<f32>) -> Self {
        let (w, h) = (source.width, source.height);
        let (s, n) = (w + 2, (w + 2) * (h + 2));
        let mut bk = Self {
            stride: s,
            cap: vec![[0.0; 4]; n],
            tr: vec![0.0; n],
            tree: vec![FREE; n],
            parent: vec![NONE; n],
            ts: vec![0; n],
            dist: vec![0; n],
            queued: vec![false; n],
            active: VecDeque::new(),
            orphans: VecDeque::new(),
            time: 0,
            flow: 0.0,
        };
        for y in 0..h {
            for x in 0..w {
                let (i, p) = (y * w + x, (y + 1) * s + x + 1);
                if x + 1 < w {
                    bk.cap[p][0] = right.data[i];
                    bk.cap[p + 1][2] = right.data[i];
                }
                if y + 1 < h {
                    bk.cap[p][1] = down.data[i];
                    bk.cap[p + s][3] = down.data[i];
                }
                // The direct path s → p → t carries min(source, sink) at once.
                let (cs, ct) = (source.data[i], sink.data[i]);
                bk.flow += f64::from(cs.min(ct));
                bk.tr[p] = cs - ct;
                if bk.tr[p] != 0.0 {
                    bk.tree[p] = if bk.tr[p] > 0.0 { SOURCE } else { SINK };
                    bk.parent[p] = TERMINAL;
                    bk.dist[p] = 1;
                    bk.set_active(p);
                }
            }
        }
        bk
    }

    fn neighbour(&self, p: usize, d: u8) -> usize {
        match d {
            0 => p + 1,
            1 => p + self.stride,
            2 => p - 1,
            _ => p - self.stride,
        }
    }

    fn set_active(&mut self, p: usize) {
        if !self.queued[p] {
            self.queued[p] = true;
            self.active.push_back(p as u32);
        }
    }

    fn set_orphan(&mut self, p: usize) {
        self.parent[p] = ORPHAN;
        self.orphans.push_back(p as u32);
    }

    /// Residual capacity of the arc from `p` to its neighbour in direction
    /// `d` when `p` is on the `tree` side (towards the sink), else the arc
    /// the other way.
    fn towards_sink(&self, tree: u8, p: usize, d: u8) -> f32 {
        if tree == SOURCE {
            self.cap[p][d as usize]
        } else {
            self.cap[self.neighbour(p, d)][(d ^ 2) as usize]
        }
    }

    fn max_flow(&mut self) {
        let mut current: Option<usize> = None;
        loop {
            let p = match current.take() {
                Some(p) if self.tree[p] != FREE => p,
                _ => loop {
                    let Some(p) = self.active.pop_front() else { return };
                    let p = p as usize;
                    self.queued[p] = false;
                    if self.tree[p] != FREE {
                        break p;
                    }
                },
            };
            let Some((from, d)) = self.grow(p) else { continue };
            // Keep growing from p after the augmentation: it may meet the
            // other tree again.
            current = Some(p);
            self.time += 1;
            self.augment(from, d);
            self.adopt();
        }
    }

    /// Grows `p`'s tree by its free neighbours; the arc `(from, d)` from the
    /// source tree into the sink tree where the trees meet.
    fn grow(&mut self, p: usize) -> Option<(usize, u8)> {
        let tree = self.tree[p];
        for d in 0..4u8 {
            if self.towards_sink(tree, p, d) <= 0.0 {
                continue;
            }
            let q = self.neighbour(p, d);
            if self.tree[q] == FREE {
                self.tree[q] = tree;
                self.parent[q] = d ^ 2;
                self.ts[q] = self.ts[p];
                self.dist[q] = self.dist[p] + 1;
                self.set_active(q);
            } else if self.tree[q] != tree {
                return Some(if tree == SOURCE { (p, d) } else { (q, d ^ 2) });
            } else if self.ts[q] <= self.ts[p] && self.dist[q] > self.dist[p] {
                // A shorter path to the terminal through p.
                self.parent[q] = d ^ 2;
                self.ts[q] = self.ts[p];
                self.dist[q] = self.dist[p] + 1;
            }
        }
        None
    }

    /// The arc into `p` from its parent (source tree) or out of `p` to its
    /// parent (sink tree): `(node, direction)` of its residual capacity.
    fn parent_arc(&self, tree: u8, p: usize) -> (usize, usize) {
        let e = self.parent[p];
        if tree == SOURCE {
            (self.neighbour(p, e), (e ^ 2) as usize)
        } else {
            (p, e as usize)
        }
    }

    /// Pushes the bottleneck along source → … → from →(d) … → sink.
    fn augment(&mut self, from: usize, d: u8) {
        let to = self.neighbour(from, d);
        let mut b = self.cap[from][d as usize];
        for (tree, start) in [(SOURCE, from), (SINK, to)] {
            let mut x = start;
            while self.parent[x] != TERMINAL {
                let (node, dir) = self.parent_arc(tree, x);
                b = b.min(self.cap[node][dir]);
                x = self.neighbour(x, self.parent[x]);
            }
            b = b.min(self.tr[x].abs());
        }
        self.cap[from][d as usize] -= b;
        self.cap[to][(d ^ 2) as usize] += b;
        for (tree, start) in [(SOURCE, from), (SINK, to)] {
            let mut x = start;
            while self.parent[x] != TERMINAL {
                let (node, dir) = self.parent_arc(tree, x);
                let y = self.neighbour(x, self.parent[x]);
                self.cap[node][dir] -= b;
                // The reverse arc: from the other end of the same edge.
                let other = if node == x { y } else { x };
                self.cap[other][dir ^ 2] += b;
                if self.cap[node][dir] == 0.0 {
                    self.set_orphan(x);
                }
                x = y;
            }
            self.tr[x] = if tree == SOURCE { self.tr[x] - b } else { self.tr[x] + b };
            if self.tr[x] == 0.0 {
                self.set_orphan(x);
            }
        }
        self.flow += f64::from(b);
    }

    /// Re-attaches every orphan to its tree through a neighbour rooted at the
    /// terminal, or frees it (orphaning its children).
    fn adopt(&mut self) {
        while let Some(x) = self.orphans.pop_front() {
            let x = x as usize;
            let tree = self.tree[x];
            let mut best: Option<(u8, u32)> = None;
            for e in 0..4u8 {
                let y = self.neighbour(x, e);
                if self.tree[y] != tree || self.towards_sink(tree, y, e ^ 2) <= 0.0 {
                    continue;
                }
                if let Some(d) = self.rooted_distance(y)
                    && best.is_none_or(|(_, b)| d < b)
                {
                    best = Some((e, d));
                }
            }
            if let Some((e, d)) = best {
                self.parent[x] = e;
                self.ts[x] = self.time;
                self.dist[x] = d + 1;
                continue;
            }
            for e in 0..4u8 {
                let y = self.neighbour(x, e);
                if self.tree[y] != tree {
                    continue;
                }
                if self.towards_sink(tree, y, e ^ 2) > 0.0 {
                    self.set_active(y);
                }
                if self.parent[y] == e ^ 2 {
                    self.set_orphan(y);
                }
            }
            self.tree[x] = FREE;
            self.parent[x] = NONE;
        }
    }

    /// Nodes from `y` to its terminal if its path there has no orphan, marking
    /// the distances along it as valid now.
    fn rooted_distance(&mut self, y: usize) -> Option<u32> {
        let mut d = 0;
        let mut z = y;
        loop {
            if self.ts[z] == self.time {
                d += self.dist[z];
                break;
            }
            d += 1;
            match self.parent[z] {
                TERMINAL => {
                    self.ts[z] = self.time;
                    self.dist[z] = 1;
                    break;
                }
                ORPHAN => return None,
                e => z = self.neighbour(z, e),
            }
        }
        let (mut z, mut dz) = (y, d);
        while self.ts[z] != self.time {
            self.ts[z] = self.time;
            self.dist[z] = dz;
            dz -= 1;
            z = self.neighbour(z, self.parent[z]);
        }
        Some(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_testkit::noise::unit_f32 as noise;

    struct Grid {
        source: Plane<f32>,
        sink: Plane<f32>,
        right: Plane<f32>,
        down: Plane<f32>,
    }

    /// Integer capacities in 0..10 (a third of them 0), so sums are exact.
    fn random_grid(w: usize, h: usize, rnd: &mut impl FnMut() -> f32) -> Grid {
        let mut plane = || {
            Plane::from_vec(
                w,
                h,
                (0..w * h).map(|_| ((rnd() * 15.0) as i32 - 5).max(0) as f32).collect(),
            )
        };
        Grid {
            source: plane(),
            sink: plane(),
            right: plane(),
            down: plane(),
        }
    }

    /// Capacity of the cut with `side[p]` = on the source's side.
    fn cut_capacity(g: &Grid, side: &[bool]) -> f64 {
        let w = g.source.width;
        let mut c = 0.0;
        for p in 0..side.len() {
            let (x, y) = (p % w, p / w);
            c += f64::from(if side[p] { g.sink.data[p] } else { g.source.data[p] });
            if x + 1 < w && side[p] != side[p + 1] {
                c += f64::from(g.right.data[p]);
            }
            if y + 1 < g.source.height && side[p] != side[p + w] {
                c += f64::from(g.down.data[p]);
            }
        }
        c
    }

    fn cut(g: &Grid) -> GridCut {
        grid_cut(&g.source, &g.sink, &g.right, &g.down).unwrap()
    }

    #[test]
    fn the_flow_is_the_brute_force_minimum_cut_on_small_grids() {
        let mut rnd = noise(0x2545_f491_4f6c_dd1d);
        for (w, h) in [(1, 1), (2, 1), (2, 2), (3, 2), (3, 3), (4, 3), (2, 6), (1, 7)] {
            for _ in 0..60 {
                let g = random_grid(w, h, &mut rnd);
                let n = w * h;
                let brute = (0..1u32 << n)
                    .map(|bits| cut_capacity(&g, &(0..n).map(|p| bits >> p & 1 == 1).collect::<Vec<_>>()))
                    .fold(f64::INFINITY, f64::min);
                let c = cut(&g);
                assert_eq!(c.flow, brute, "{w}×{h}");
                assert_eq!(
                    cut_capacity(&g, &c.source_side.data),
                    c.flow,
                    "{w}×{h}: the labels are not a minimum cut"
                );
            }
        }
    }

    #[test]
    fn labels_are_a_minimum_cut_on_a_larger_grid() {
        let mut rnd = noise(7);
        let g = random_grid(60, 45, &mut rnd);
        let c = cut(&g);
        assert!(c.flow > 0.0);
        assert_eq!(cut_capacity(&g, &c.source_side.data), c.flow);
        // Moving any single pixel across does not lower the cut.
        let mut side = c.source_side.data.clone();
        for p in 0..side.len() {
            side[p] = !side[p];
            assert!(cut_capacity(&g, &side) >= c.flow);
            side[p] = !side[p];
        }
    }

    #[test]
    fn a_pixel_tied_to_a_terminal_is_never_cut_from_it() {
        let mut rnd = noise(11);
        let (w, h) = (40, 30);
        for _ in 0..10 {
            let mut g = random_grid(w, h, &mut rnd);
            // Strong n-links, so the cut would like to move the tied pixels.
            g.right.data.iter_mut().chain(&mut g.down.data).for_each(|c| *c *= 20.0);
            let mut forced = vec![None; w * h];
            for (p, f) in forced.iter_mut().enumerate() {
                let r = rnd();
                if r < 0.05 {
                    g.source.data[p] = f32::INFINITY;
                    *f = Some(true);
                } else if r < 0.10 {
                    g.sink.data[p] = f32::INFINITY;
                    *f = Some(false);
                }
            }
            let c = cut(&g);
            for (p, f) in forced.iter().enumerate() {
                if let Some(side) = f {
                    assert_eq!(c.source_side.data[p], *side, "pixel {p}");
                }
            }
            assert!(c.flow.is_finite());
            assert_eq!(cut_capacity(&g, &c.source_side.data), c.flow);
        }
    }

    #[test]
    fn a_seam_between_forced_halves_follows_the_cheapest_column() {
        // Left column source, right column sink, all n-links 5 except a cheap
        // vertical line of horizontal links at x = 6 → 7.
        let (w, h) = (10, 8);
        let mut source = Plane::filled(w, h, 0.0);
        let mut sink = Plane::filled(w, h, 0.0);
        let mut right = Plane::filled(w, h, 5.0);
        for y in 0..h {
            source.data[y * w] = f32::INFINITY;
            sink.data[y * w + w - 1] = f32::INFINITY;
            right.data[y * w + 6] = 1.0;
        }
        let c = grid_cut(&source, &sink, &right, &Plane::filled(w, h, 5.0)).unwrap();
        assert_eq!(c.flow, h as f64);
        for p in 0..w * h {
            assert_eq!(c.source_side.data[p], p % w <= 6);
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let ok = Plane::filled(3, 2, 1.0);
        let small = Plane::filled(2, 2, 1.0);
        assert_eq!(
            grid_cut(&ok, &ok, &small, &ok).unwrap_err(),
            GraphCutError::SizeMismatch {
                plane: "right",
                got_width: 2,
                got_height: 2,
                width: 3,
                height: 2
            }
        );
        let mut bad = ok.clone();
        bad.data[4] = f32::NAN;
        assert!(matches!(
            grid_cut(&ok, &bad, &ok, &ok).unwrap_err(),
            GraphCutError::BadCapacity {
                plane: "sink",
                x: 1,
                y: 1,
                ..
            }
        ));
        bad.data[4] = -1.0;
        assert!(matches!(
            grid_cut(&bad, &ok, &ok, &ok).unwrap_err(),
            GraphCutError::BadCapacity { plane: "source", .. }
        ));
        bad.data[4] = f32::INFINITY;
        assert!(matches!(
            grid_cut(&ok, &ok, &ok, &bad).unwrap_err(),
            GraphCutError::BadCapacity { plane: "down", .. }
        ));
        assert_eq!(
            grid_cut(&bad, &bad, &ok, &ok).unwrap_err(),
            GraphCutError::TiedToBoth { x: 1, y: 1 }
        );
        // An empty grid is a valid, empty cut.
        let empty = Plane::filled(0, 0, 0.0);
        assert_eq!(grid_cut(&empty, &empty, &empty, &empty).unwrap().flow, 0.0);
    }
}

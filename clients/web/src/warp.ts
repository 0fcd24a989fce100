// The preview's warp as the page draws it: the daemon's WarpField (3dWarping's
// solved grid, before its smoothing) made smooth by its uniform cubic B-spline
// on a finer grid, as the protocol specifies and the daemon itself does
// (caric_geometry's grid_spline; test/grid_spline.json holds the daemon's
// numbers). Pure: the WebGL layer (gl.ts) draws the triangles.

import type { WarpField } from "./gen/caricshop/v1/caricshop_pb";

/** The photo drawn through a grid of triangles: where each vertex is drawn
 * (`positions`) and which photo point it shows (`rest`), photo px, two
 * floats a vertex; three vertex indices a triangle. */
export interface WarpMesh {
  positions: Float32Array;
  rest: Float32Array;
  indices: Uint32Array;
}

/** Fine cells no larger than this on the screen (device px). The daemon's
 * JPEG previews use 4; the spline is smooth enough that 8 px chords do not
 * show, and a face zoomed to fill a tablet's screen then takes about 40,000
 * triangles instead of 160,000. */
export const SCREEN_CELL = 8;
/** A solved cell is split at most this many times each way, and the fine
 * grid has at most MAX_VERTICES vertices. */
export const MAX_SUBDIVISION = 16;
export const MAX_VERTICES = 60_000;

/** How many fine cells each solved cell of `field` is split into, each way,
 * for cells of at most SCREEN_CELL device px at `scale` device px per
 * photo px (within MAX_SUBDIVISION and MAX_VERTICES). */
export function subdivision(field: WarpField, scale: number): number {
  const cell = Math.max((field.x1 - field.x0) / Math.max(1, field.columns - 1), (field.y1 - field.y0) / Math.max(1, field.rows - 1));
  const cells = Math.max(1, (field.columns - 1) * (field.rows - 1));
  const k = Math.min(Math.ceil((cell * scale) / SCREEN_CELL), MAX_SUBDIVISION, Math.floor(Math.sqrt(MAX_VERTICES / cells)));
  return Math.max(Number.isFinite(k) ? k : 1, 1);
}

/** `(nx−1)k+1 × (ny−1)k+1` values, two floats each, row by row: the uniform
 * cubic B-spline of `values` (nx × ny, two floats each, zero on the border),
 * continued oddly beyond the border (value(−i) = −value(i)), sampled with
 * each cell split k × k. */
export function gridSpline(nx: number, ny: number, values: ArrayLike<number>, k: number): Float32Array {
  if (nx < 1 || ny < 1 || k < 1 || values.length !== 2 * nx * ny) throw new Error(`gridSpline: ${nx}×${ny} grid, ${values.length} values, k ${k}`);
  const fx = (nx - 1) * k + 1;
  const fy = (ny - 1) * k + 1;
  const weights = phaseWeights(k);
  // Along x for every coarse row, then along y for every fine column.
  const rows = new Float64Array(2 * fx * ny);
  for (let j = 0; j < ny; j++) {
    const line = continued(nx, (i) => [values[2 * (j * nx + i)], values[2 * (j * nx + i) + 1]]);
    splineLine(line, weights, (a, x, y) => {
      rows[2 * (j * fx + a)] = x;
      rows[2 * (j * fx + a) + 1] = y;
    });
  }
  const out = new Float32Array(2 * fx * fy);
  for (let i = 0; i < fx; i++) {
    const line = continued(ny, (j) => [rows[2 * (j * fx + i)], rows[2 * (j * fx + i) + 1]]);
    splineLine(line, weights, (b, x, y) => {
      out[2 * (b * fx + i)] = x;
      out[2 * (b * fx + i) + 1] = y;
    });
  }
  return out;
}

/** The field's warp on its grid split `k × k`: positions the photo's rest
 * points are drawn at, triangles split as the protocol says. */
export function warpMesh(field: WarpField, k: number): WarpMesh {
  const nx = field.columns;
  const ny = field.rows;
  const fx = (nx - 1) * k + 1;
  const fy = (ny - 1) * k + 1;
  const smooth = gridSpline(nx, ny, field.displacement, k);
  const hx = (field.x1 - field.x0) / (fx - 1);
  const hy = (field.y1 - field.y0) / (fy - 1);
  const rest = new Float32Array(2 * fx * fy);
  const positions = new Float32Array(2 * fx * fy);
  for (let v = 0; v < fx * fy; v++) {
    rest[2 * v] = field.x0 + (v % fx) * hx;
    rest[2 * v + 1] = field.y0 + Math.floor(v / fx) * hy;
    positions[2 * v] = rest[2 * v] + smooth[2 * v];
    positions[2 * v + 1] = rest[2 * v + 1] + smooth[2 * v + 1];
  }
  const indices = new Uint32Array(6 * (fx - 1) * (fy - 1));
  let t = 0;
  for (let j = 0; j + 1 < fy; j++) {
    for (let i = 0; i + 1 < fx; i++) {
      const c = j * fx + i;
      indices.set([c, c + 1, c + fx + 1, c, c + fx + 1, c + fx], t);
      t += 6;
    }
  }
  return { positions, rest, indices };
}

/** The cubic B-spline's four weights at each of the k phases t = a/k. */
function phaseWeights(k: number): number[][] {
  return Array.from({ length: k }, (_, a) => {
    const t = a / k;
    const s = 1 - t;
    return [(s * s * s) / 6, (3 * t ** 3 - 6 * t * t + 4) / 6, (-3 * t ** 3 + 3 * t * t + 3 * t + 1) / 6, t ** 3 / 6];
  });
}

/** n values with the odd continuation the spline's support reaches: one
 * before (−values[1]), one after (−values[n−2]), and a last that only gets
 * weight 0; a single value is continued as itself. */
function continued(n: number, value: (i: number) => [number, number]): [number, number][] {
  const line: [number, number][] = [[0, 0]];
  for (let i = 0; i < n; i++) line.push(value(i));
  const neg = (p: [number, number]): [number, number] => [-p[0], -p[1]];
  line[0] = n === 1 ? line[1] : neg(line[2]);
  line.push(n === 1 ? line[1] : neg(line[n - 1]));
  line.push([0, 0]);
  return line;
}

/** The spline of a continued line at every fine index up to its last coarse
 * value. */
function splineLine(line: [number, number][], weights: number[][], put: (a: number, x: number, y: number) => void): void {
  const k = weights.length;
  const n = line.length - 3;
  for (let i = 0; i < n; i++) {
    const phases = i + 1 === n ? 1 : k;
    const [c0, c1, c2, c3] = [line[i], line[i + 1], line[i + 2], line[i + 3]];
    for (let p = 0; p < phases; p++) {
      const w = weights[p];
      put(i * k + p, w[0] * c0[0] + w[1] * c1[0] + w[2] * c2[0] + w[3] * c3[0], w[0] * c0[1] + w[1] * c1[1] + w[2] * c2[1] + w[3] * c3[1]);
    }
  }
}

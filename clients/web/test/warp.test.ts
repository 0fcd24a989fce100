// The page's drawing of the preview's warp (warp.ts) against the daemon's own
// numbers: the B-spline of tests/fixtures/grid_spline.json, which the
// geometry crate's test keeps equal to caric_geometry's grid_spline.

import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { test } from "node:test";
import { create } from "@bufbuild/protobuf";
import { WarpFieldSchema } from "../src/gen/caricshop/v1/caricshop_pb";
import { gridSpline, MAX_SUBDIVISION, MAX_VERTICES, subdivision, warpMesh } from "../src/warp";

const fixture = JSON.parse(readFileSync(join(process.cwd(), "../../tests/fixtures/grid_spline.json"), "utf8")) as {
  nx: number;
  ny: number;
  k: number;
  values: number[];
  spline: number[];
};

test("the page's B-spline is the daemon's", () => {
  const ours = gridSpline(fixture.nx, fixture.ny, fixture.values, fixture.k);
  assert.equal(ours.length, fixture.spline.length);
  const worst = Math.max(...fixture.spline.map((v, i) => Math.abs(v - ours[i])));
  // Float32 output of a float64 computation of values up to ~8.
  assert.ok(worst < 1e-5, `max |page − daemon| ${worst}`);
  assert.ok(fixture.spline.some((v) => Math.abs(v) > 1), "the fixture's field is not flat");
});

test("a field's mesh: rest points on the region's grid, moved by the spline, two triangles a fine cell", () => {
  const field = create(WarpFieldSchema, { x0: 10, y0: 20, x1: 60, y1: 60, columns: fixture.nx, rows: fixture.ny, displacement: fixture.values });
  const k = 2;
  const mesh = warpMesh(field, k);
  const fx = (fixture.nx - 1) * k + 1;
  const fy = (fixture.ny - 1) * k + 1;
  assert.equal(mesh.rest.length, 2 * fx * fy);
  assert.equal(mesh.indices.length, 6 * (fx - 1) * (fy - 1));
  assert.deepEqual([mesh.rest[0], mesh.rest[1]], [10, 20]);
  assert.deepEqual([mesh.rest[2 * (fx * fy - 1)], mesh.rest[2 * (fx * fy - 1) + 1]], [60, 60]);
  // The border stays; every solved vertex moves by its own displacement
  // (the spline at a coarse vertex is the B-spline average of its neighbours, not the value: only check it moved).
  const spline = gridSpline(fixture.nx, fixture.ny, fixture.values, k);
  for (let v = 0; v < fx * fy; v++) {
    const [i, j] = [v % fx, Math.floor(v / fx)];
    const d = [mesh.positions[2 * v] - mesh.rest[2 * v], mesh.positions[2 * v + 1] - mesh.rest[2 * v + 1]];
    if (i === 0 || j === 0 || i === fx - 1 || j === fy - 1) assert.ok(Math.hypot(d[0], d[1]) < 1e-5, `border vertex ${i},${j} moved`);
    assert.ok(Math.abs(d[0] - spline[2 * v]) < 1e-4 && Math.abs(d[1] - spline[2 * v + 1]) < 1e-4);
  }
  // The first fine cell's triangles as the protocol splits it.
  assert.deepEqual(Array.from(mesh.indices.slice(0, 6)), [0, 1, fx + 1, 0, fx + 1, fx]);
});

test("fine cells of at most 8 device px at the zoom, within 1, MAX_SUBDIVISION and MAX_VERTICES", () => {
  const field = create(WarpFieldSchema, { x0: 0, y0: 0, x1: 160, y1: 80, columns: 11, rows: 6 });
  // 16 px cells: at 1 device px per photo px, 2 fine cells of 8 px.
  assert.equal(subdivision(field, 1), 2);
  assert.equal(subdivision(field, 0.1), 1);
  assert.equal(subdivision(field, 3), 6);
  assert.equal(subdivision(field, 100), MAX_SUBDIVISION);
  // A large face's grid: the vertex cap.
  const large = create(WarpFieldSchema, { x0: 0, y0: 0, x1: 1600, y1: 1600, columns: 101, rows: 101 });
  const k = subdivision(large, 4);
  assert.ok(k < 8 && (100 * k + 1) ** 2 <= MAX_VERTICES * 1.05, `k ${k}`);
});

// The 3D face's pure parts (face.ts): the views' turns and the normals.

import assert from "node:assert/strict";
import { test } from "node:test";
import { holeCaps, orbitView, SIDE_VIEW, vertexNormals } from "../src/face";

const close = (a: ArrayLike<number>, b: ArrayLike<number>, what: string) =>
  assert.ok(Array.from(a).every((v, i) => Math.abs(v - b[i]) < 1e-6), `${what}: ${Array.from(a)} vs ${Array.from(b)}`);

test("the 3D view starts frontal and turned a quarter is the side view", () => {
  close(orbitView(0, 0), [1, 0, 0, 0, 1, 0, 0, 0, 1], "no turn");
  close(orbitView(Math.PI / 2, 0), SIDE_VIEW, "a quarter turn");
  // A turn is a rotation: its columns are orthonormal.
  const m = orbitView(0.7, -0.4);
  for (let i = 0; i < 3; i++)
    for (let j = 0; j < 3; j++) {
      const dot = [0, 1, 2].reduce((s, k) => s + m[3 * i + k] * m[3 * j + k], 0);
      assert.ok(Math.abs(dot - (i === j ? 1 : 0)) < 1e-6);
    }
});

test("normals point toward the photo's camera on the front of a face", () => {
  // A square seen in the photo (y down), nearer the camera in its middle
  // (z into the photo): two triangles either winding.
  const xyz = Float32Array.from([0, 0, 0, 10, 0, 0, 10, 10, 0, 0, 10, 0, 5, 5, -3]);
  for (const triangles of [[0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4], [0, 4, 1, 1, 4, 2, 2, 4, 3, 3, 4, 0]]) {
    const n = vertexNormals(xyz, Uint32Array.from(triangles));
    close([n[12], n[13], n[14]], [0, 0, -1], "the apex's normal, to the camera");
    for (let v = 0; v < 5; v++) assert.ok(Math.abs(Math.hypot(n[3 * v], n[3 * v + 1], n[3 * v + 2]) - 1) < 1e-6, "unit");
  }
});

test("the openings are capped, the outer rim is not", () => {
  // A 4×4 grid of vertices (16) with its middle square left open: 8 quads.
  const tri: number[] = [];
  for (let j = 0; j < 3; j++)
    for (let i = 0; i < 3; i++) {
      if (i === 1 && j === 1) continue;
      const a = 4 * j + i;
      tri.push(a, a + 1, a + 5, a, a + 5, a + 4);
    }
  const caps = holeCaps(tri, 16);
  assert.deepEqual(caps.loops.length, 1, "one opening");
  assert.deepEqual([...caps.loops[0]].sort((a, b) => a - b), [5, 6, 9, 10]);
  // Closed: every edge of the capped mesh but the rim's has its twin.
  const all = [...tri, ...caps.triangles];
  const edges = new Set<string>();
  for (let t = 0; t < all.length; t += 3) for (let k = 0; k < 3; k++) edges.add(`${all[t + k]},${all[t + ((k + 1) % 3)]}`);
  const open = [...edges].filter((e) => !edges.has(e.split(",").reverse().join(",")));
  assert.equal(open.length, 12, "the rim's 12 edges only");
  assert.ok(caps.triangles.every((v, i) => i % 3 !== 2 || v === 16), "each cap fans about the new vertex");
});

// The 3D face's pure parts (face.ts): the views' turns and the normals.

import assert from "node:assert/strict";
import { test } from "node:test";
import { orbitView, SIDE_VIEW, vertexNormals } from "../src/face";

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

// The 3D face as the page draws it (the side view's face, the 3D view):
// per-vertex normals of M_c, where M faced the photo's camera (where the
// photo is its texture), and the views' turns. Pure: gl.ts draws it.

import type { FaceMesh } from "./gen/caricshop/v1/caricshop_pb";

/** What gl.ts draws: the mesh's triangles; M_c (`xyz`) and its normals; M
 * on the photo (`photo`, its texture coordinates in photo px) and how much
 * each vertex faced the photo's camera (`seen`, 0–1); the face's frame. */
export interface FaceDraw {
  triangles: Uint32Array;
  xyz: Float32Array;
  normals: Float32Array;
  photo: Float32Array;
  seen: Float32Array;
  axes: Float32Array;
  centre: Float32Array;
}

/** Each session's mesh's caps, found once (the mesh comes once a session). */
const capsOf = new WeakMap<FaceMesh, { loops: number[][]; triangles: number[] }>();

/** The face of `mesh` at M_c = `xyz` (three floats a vertex, photo px),
 * its openings (eyes, mouth) capped (see [`holeCaps`]), so a turned face
 * shows the photo's eyes and mouth rather than the background through them. */
export function faceDraw(mesh: FaceMesh, xyz: ArrayLike<number>): FaceDraw {
  let caps = capsOf.get(mesh);
  if (!caps) capsOf.set(mesh, (caps = holeCaps(mesh.triangles, mesh.photoXyz.length / 3)));
  const triangles = Uint32Array.from([...mesh.triangles, ...caps.triangles]);
  const photo = withCentroids(mesh.photoXyz, caps.loops);
  const photoNormals = vertexNormals(photo, triangles);
  // z is into the photo: a vertex faces the camera where its normal's z < 0.
  const seen = new Float32Array(photo.length / 3);
  for (let v = 0; v < seen.length; v++) seen[v] = smoothstep(0.05, 0.35, -photoNormals[3 * v + 2]);
  const current = withCentroids(xyz, caps.loops);
  return {
    triangles,
    xyz: current,
    normals: vertexNormals(current, triangles),
    photo,
    seen,
    axes: Float32Array.from(mesh.axes),
    centre: Float32Array.from(mesh.centre),
  };
}

/** The mesh's openings but its outer rim (the longest boundary loop),
 * each as the loop of its boundary vertices, and the triangles that cap
 * them: a fan about a new vertex per loop (index `vertexCount + k`), wound
 * as the triangles beside it. */
export function holeCaps(triangles: ArrayLike<number>, vertexCount: number): { loops: number[][]; triangles: number[] } {
  // A boundary edge a→b is one whose twin b→a no triangle has.
  const edges = new Set<number>();
  const key = (a: number, b: number) => a * vertexCount + b;
  for (let t = 0; t + 2 < triangles.length; t += 3)
    for (let k = 0; k < 3; k++) edges.add(key(triangles[t + k], triangles[t + ((k + 1) % 3)]));
  const next = new Map<number, number>();
  for (const e of edges) {
    const [a, b] = [Math.floor(e / vertexCount), e % vertexCount];
    if (!edges.has(key(b, a))) next.set(a, b);
  }
  const loops: number[][] = [];
  const done = new Set<number>();
  for (const start of next.keys()) {
    if (done.has(start)) continue;
    const loop: number[] = [];
    for (let v: number | undefined = start; v !== undefined && !done.has(v); v = next.get(v)) {
      done.add(v);
      loop.push(v);
    }
    loops.push(loop);
  }
  loops.sort((a, b) => b.length - a.length);
  const holes = loops.slice(1).filter((l) => l.length >= 3);
  const fan: number[] = [];
  holes.forEach((loop, k) => {
    // The cap's edge b→a pairs with the mesh's boundary edge a→b.
    for (let i = 0; i < loop.length; i++) fan.push(loop[(i + 1) % loop.length], loop[i], vertexCount + k);
  });
  return { loops: holes, triangles: fan };
}

/** `xyz` (three floats a vertex) with each loop's centroid after it. */
function withCentroids(xyz: ArrayLike<number>, loops: number[][]): Float32Array {
  const out = new Float32Array(xyz.length + 3 * loops.length);
  out.set(Array.from(xyz));
  loops.forEach((loop, k) => {
    for (let c = 0; c < 3; c++) out[xyz.length + 3 * k + c] = loop.reduce((s, v) => s + xyz[3 * v + c], 0) / loop.length;
  });
  return out;
}

/** Unit area-weighted vertex normals of `xyz` (three floats a vertex),
 * pointing toward the photo's camera (−z) on the face's front: the
 * triangles' winding decides, turned so that most of them agree. */
export function vertexNormals(xyz: Float32Array, triangles: Uint32Array): Float32Array {
  const n = new Float32Array(xyz.length);
  let towardCamera = 0;
  for (let t = 0; t + 2 < triangles.length; t += 3) {
    const [a, b, c] = [triangles[t], triangles[t + 1], triangles[t + 2]];
    const e1 = [0, 1, 2].map((k) => xyz[3 * b + k] - xyz[3 * a + k]);
    const e2 = [0, 1, 2].map((k) => xyz[3 * c + k] - xyz[3 * a + k]);
    const f = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    towardCamera += f[2] < 0 ? 1 : -1;
    for (const v of [a, b, c]) for (let k = 0; k < 3; k++) n[3 * v + k] += f[k];
  }
  const sign = towardCamera >= 0 ? 1 : -1;
  for (let v = 0; v < n.length / 3; v++) {
    const len = Math.hypot(n[3 * v], n[3 * v + 1], n[3 * v + 2]) || 1;
    for (let k = 0; k < 3; k++) n[3 * v + k] = (sign * n[3 * v + k]) / len;
  }
  return n;
}

/** The side view's turn of the face's own axes (column-major 3×3): a point
 * c shows at (c_z, c_y), depth −c_x (the subject's left cheek nearest), as
 * the side curves are drawn. */
export const SIDE_VIEW = Float32Array.from([0, 0, -1, 0, 1, 0, 1, 0, 0]);

/** The 3D view's turn: `yaw` about the face's vertical axis (at π/2 the side
 * view), then `pitch` about its horizontal one; column-major. */
export function orbitView(yaw: number, pitch: number): Float32Array {
  const [cy, sy, cp, sp] = [Math.cos(yaw), Math.sin(yaw), Math.cos(pitch), Math.sin(pitch)];
  // Rx(pitch) · Ry(yaw), Ry: x' = cy·x + sy·z, z' = −sy·x + cy·z.
  const ry = [cy, 0, -sy, 0, 1, 0, sy, 0, cy];
  const rx = [1, 0, 0, 0, cp, sp, 0, -sp, cp];
  const out = new Float32Array(9);
  for (let col = 0; col < 3; col++) {
    for (let row = 0; row < 3; row++) {
      let v = 0;
      for (let k = 0; k < 3; k++) v += rx[3 * k + row] * ry[3 * col + k];
      out[3 * col + row] = v;
    }
  }
  return out;
}

function smoothstep(a: number, b: number, x: number): number {
  const t = Math.min(Math.max((x - a) / (b - a), 0), 1);
  return t * t * (3 - 2 * t);
}

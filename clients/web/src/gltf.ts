// The 3D caricature as a binary glTF 2.0 file (GLB): M_c textured with the
// synthesized picture, which shows the caricature where M_c projects into it.
// Pure: the page offers the bytes as a download.

import type { FaceMesh } from "./gen/caricshop/v1/caricshop_pb";
import type { Size } from "./camera";
import { vertexNormals } from "./face";

/** `mesh` at M_c = `xyz` (photo px), in the face's own frame in metres
 * (glTF: y up, the face looking toward +z), texture coordinates where each
 * vertex is in the `size` picture, and the picture (`png`) as its texture. */
export function caricatureGlb(mesh: FaceMesh, xyz: ArrayLike<number>, png: Uint8Array, size: Size): Uint8Array {
  const n = xyz.length / 3;
  const axes = mesh.axes;
  const centre = mesh.centre;
  // Photo px → the face's axes in mm (x right, y down, z into the photo) →
  // glTF metres.
  const scale = mesh.pxPerMm > 0 ? mesh.pxPerMm : 1;
  const positions = new Float32Array(3 * n);
  const uvs = new Float32Array(2 * n);
  for (let v = 0; v < n; v++) {
    const d = [0, 1, 2].map((k) => xyz[3 * v + k] - centre[k]);
    const c = [0, 1, 2].map((a) => (axes[3 * a] * d[0] + axes[3 * a + 1] * d[1] + axes[3 * a + 2] * d[2]) / scale);
    positions.set([c[0] * 1e-3, -c[1] * 1e-3, -c[2] * 1e-3], 3 * v);
    uvs.set([xyz[3 * v] / size.width, xyz[3 * v + 1] / size.height], 2 * v);
  }
  // The photo's counter-clockwise (y down) is clockwise with y up: reversed.
  const indices = new Uint32Array(mesh.triangles.length);
  for (let t = 0; t + 2 < mesh.triangles.length; t += 3) indices.set([mesh.triangles[t], mesh.triangles[t + 2], mesh.triangles[t + 1]], t);
  const normals = vertexNormals(positions, indices).map((c) => -c);
  const parts = [positions, normals, uvs, indices, png].map((a) => new Uint8Array(a.buffer, a.byteOffset, a.byteLength));
  const views: { byteOffset: number; byteLength: number }[] = [];
  let length = 0;
  for (const p of parts) {
    views.push({ byteOffset: length, byteLength: p.byteLength });
    length += pad4(p.byteLength);
  }
  const bin = new Uint8Array(length);
  parts.forEach((p, k) => bin.set(p, views[k].byteOffset));
  const { min, max } = bounds(positions);
  const json = {
    asset: { version: "2.0", generator: "caricshop tablet page" },
    scene: 0,
    scenes: [{ nodes: [0] }],
    nodes: [{ mesh: 0, name: "caricature" }],
    meshes: [{ primitives: [{ attributes: { POSITION: 0, NORMAL: 1, TEXCOORD_0: 2 }, indices: 3, material: 0 }] }],
    materials: [{ pbrMetallicRoughness: { baseColorTexture: { index: 0 }, metallicFactor: 0, roughnessFactor: 1 }, doubleSided: true }],
    textures: [{ source: 0, sampler: 0 }],
    samplers: [{ magFilter: 9729, minFilter: 9987 }],
    images: [{ bufferView: 4, mimeType: "image/png" }],
    buffers: [{ byteLength: bin.byteLength }],
    bufferViews: [
      { buffer: 0, ...views[0], target: 34962 },
      { buffer: 0, ...views[1], target: 34962 },
      { buffer: 0, ...views[2], target: 34962 },
      { buffer: 0, ...views[3], target: 34963 },
      { buffer: 0, ...views[4] },
    ],
    accessors: [
      { bufferView: 0, componentType: 5126, count: n, type: "VEC3", min, max },
      { bufferView: 1, componentType: 5126, count: n, type: "VEC3" },
      { bufferView: 2, componentType: 5126, count: n, type: "VEC2" },
      { bufferView: 3, componentType: 5125, count: indices.length, type: "SCALAR" },
    ],
  };
  return glbContainer(json, bin);
}

/** The GLB container: a 12-byte header, the JSON chunk (space-padded) and
 * the BIN chunk (zero-padded), each 4-byte aligned. */
function glbContainer(json: unknown, bin: Uint8Array): Uint8Array {
  const text = new TextEncoder().encode(JSON.stringify(json));
  const jsonLength = pad4(text.byteLength);
  const total = 12 + 8 + jsonLength + 8 + bin.byteLength;
  const out = new Uint8Array(total);
  const view = new DataView(out.buffer);
  view.setUint32(0, 0x46546c67, true); // "glTF"
  view.setUint32(4, 2, true);
  view.setUint32(8, total, true);
  view.setUint32(12, jsonLength, true);
  view.setUint32(16, 0x4e4f534a, true); // "JSON"
  out.fill(0x20, 20, 20 + jsonLength);
  out.set(text, 20);
  const at = 20 + jsonLength;
  view.setUint32(at, bin.byteLength, true);
  view.setUint32(at + 4, 0x004e4942, true); // "BIN\0"
  out.set(bin, at + 8);
  return out;
}

function pad4(n: number): number {
  return (n + 3) & ~3;
}

function bounds(p: Float32Array): { min: number[]; max: number[] } {
  const min = [Infinity, Infinity, Infinity];
  const max = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.length; i++) {
    min[i % 3] = Math.min(min[i % 3], p[i]);
    max[i % 3] = Math.max(max[i % 3], p[i]);
  }
  return { min, max };
}

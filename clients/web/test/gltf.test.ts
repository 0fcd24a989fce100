// The 3D caricature's glTF (gltf.ts): a valid GLB container, the mesh in the
// face's frame in metres, texture coordinates on the picture, the picture
// inside.

import assert from "node:assert/strict";
import { test } from "node:test";
import { create } from "@bufbuild/protobuf";
import { FaceMeshSchema } from "../src/gen/caricshop/v1/caricshop_pb";
import { caricatureGlb } from "../src/gltf";

/** The GLB's JSON and BIN chunks, checking its header. */
function chunks(glb: Uint8Array): { json: any; bin: Uint8Array } {
  const view = new DataView(glb.buffer, glb.byteOffset, glb.byteLength);
  assert.equal(view.getUint32(0, true), 0x46546c67, "magic glTF");
  assert.equal(view.getUint32(4, true), 2, "version 2");
  assert.equal(view.getUint32(8, true), glb.byteLength, "total length");
  const jsonLength = view.getUint32(12, true);
  assert.equal(view.getUint32(16, true), 0x4e4f534a, "JSON chunk");
  assert.equal(jsonLength % 4, 0);
  const json = JSON.parse(new TextDecoder().decode(glb.subarray(20, 20 + jsonLength)));
  const at = 20 + jsonLength;
  assert.equal(view.getUint32(at + 4, true), 0x004e4942, "BIN chunk");
  return { json, bin: glb.subarray(at + 8, at + 8 + view.getUint32(at, true)) };
}

test("a caricature's GLB: the mesh in metres in the face's frame, UVs on the picture, the picture inside", () => {
  // A square face 100 px wide, centred at (500, 400), its middle 30 px nearer the camera; 5 px a mm.
  const xyz = [450, 350, 0, 550, 350, 0, 550, 450, 0, 450, 450, 0, 500, 400, -30];
  const mesh = create(FaceMeshSchema, {
    triangles: [0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4],
    photoXyz: xyz,
    axes: [1, 0, 0, 0, 1, 0, 0, 0, 1],
    centre: [500, 400, 0],
    pxPerMm: 5,
  });
  const png = Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 1, 2, 3]);
  const { json, bin } = chunks(caricatureGlb(mesh, xyz, png, { width: 1000, height: 800 }));
  assert.equal(json.asset.version, "2.0");
  assert.equal(json.buffers[0].byteLength, bin.byteLength);
  const [pos, nor, uv, idx] = json.accessors;
  assert.deepEqual([pos.count, nor.count, uv.count, idx.count], [5, 5, 5, 12]);
  const floats = (a: any) => new Float32Array(bin.buffer.slice(bin.byteOffset + json.bufferViews[a.bufferView].byteOffset, bin.byteOffset + json.bufferViews[a.bufferView].byteOffset + json.bufferViews[a.bufferView].byteLength));
  const p = floats(pos);
  // 50 px = 10 mm = 0.01 m from the centre; y up; the nearer middle toward +z.
  assert.ok(Math.abs(p[0] + 0.01) < 1e-6 && Math.abs(p[1] - 0.01) < 1e-6, `corner ${p.slice(0, 3)}`);
  assert.ok(Math.abs(p[14] - 0.006) < 1e-6, `apex z ${p[14]}`);
  assert.deepEqual(pos.min.map((v: number) => Math.round(v * 1e4)), [-100, -100, 0]);
  const n = floats(nor);
  assert.ok(n[14] > 0.99, "the apex's normal faces the viewer (+z)");
  const t = floats(uv);
  assert.ok(Math.abs(t[0] - 0.45) < 1e-6 && Math.abs(t[1] - 350 / 800) < 1e-6, `uv ${t.slice(0, 2)}`);
  const view = json.bufferViews[json.images[0].bufferView];
  assert.deepEqual(Array.from(bin.subarray(view.byteOffset, view.byteOffset + view.byteLength)), Array.from(png));
  assert.equal(json.images[0].mimeType, "image/png");
  const i = new Uint32Array(bin.buffer.slice(bin.byteOffset + json.bufferViews[idx.bufferView].byteOffset, bin.byteOffset + json.bufferViews[idx.bufferView].byteOffset + 48));
  assert.deepEqual(Array.from(i.slice(0, 3)), [0, 4, 1], "wound counter-clockwise with y up");
});

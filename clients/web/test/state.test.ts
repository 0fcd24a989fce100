// The reducer alone (node --test, bundled by esbuild): event numbering, move
// batching, which answer's curves show, refusals, the preview size, the
// refinements (mouth template, ear edit).

import assert from "node:assert/strict";
import { test } from "node:test";
import { create } from "@bufbuild/protobuf";
import { PreviewKind, ServerEventSchema, Tool, View, type ClientEvent } from "../src/gen/caricshop/v1/caricshop_pb";
import { FACE_FILL, MAX_SCALE, toCanvas, toPhoto } from "../src/camera";
import { type Action, type Effect, type State, decimate, drawsWarp, faceAt, initial, previewSize, reduce } from "../src/state";

const box = { width: 700, height: 800 };
const photo = { bytes: new Uint8Array([1, 2, 3]), image: {} as ImageBitmap, size: { width: 910, height: 1137 } };
const curves = (view: View, y: number) => ({ view, curves: [{ name: "nose", closed: true, xy: [10, y, 20, y, 15, y + 10] }] });
const s = (x: number, y: number, tMs = 0) => ({ x, y, pressure: 0.5, tMs });

/** Reduces the actions in turn, collecting every effect. */
function run(state: State, actions: Action[]): [State, Effect[]] {
  const effects: Effect[] = [];
  for (const a of actions) {
    const [next, e] = reduce(state, a);
    state = next;
    effects.push(...e);
  }
  return [state, effects];
}

const sent = (effects: Effect[]) => effects.flatMap((e) => (e.kind === "send" ? e.events : []));
const cases = (events: { event: ClientEvent }[]) => events.map((n) => n.event.event.case);

function opened(): State {
  const [state, effects] = run(initial(box, 2), [
    { kind: "photo", photo, saved: null },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), side: curves(View.SIDE, 50), faces: [{}] } } }) },
  ]);
  const attach = effects.find((e) => e.kind === "attach");
  assert.ok(attach && attach.kind === "attach");
  const open = attach.event.event;
  assert.equal(open.case, "open");
  assert.deepEqual(open.value.previewSize && { w: open.value.previewSize.width, h: open.value.previewSize.height }, { w: 895, h: 1118 });
  return state;
}

test("a stroke is numbered from 1, its moves batched into one StrokeMove a frame", () => {
  const [state, effects] = run(opened(), [
    { kind: "penDown", sample: s(1, 1) },
    { kind: "penMove", samples: [s(2, 2)] },
    { kind: "penMove", samples: [s(3, 3), s(4, 4)] },
    { kind: "frame" },
    { kind: "frame" },
    { kind: "penMove", samples: [s(5, 5)] },
    { kind: "penUp", samples: [], at: 10 },
  ]);
  const events = sent(effects);
  assert.deepEqual(events.map((n) => n.index), [1, 2, 3]);
  assert.deepEqual(cases(events), ["strokeBegin", "strokeMove", "strokeEnd"]);
  const [begin, move, end] = events.map((n) => n.event.event.value);
  assert.deepEqual(begin && "tool" in begin && [begin.tool, begin.view], [Tool.DRAW, View.FRONT]);
  assert.deepEqual(move && "samples" in move && move.samples.map((p) => p.x), [2, 3, 4]);
  // The unsent sample rides on StrokeEnd; only the first unsent one asked for a frame.
  assert.deepEqual(end && "samples" in end && end.samples.map((p) => p.x), [5]);
  assert.equal(effects.filter((e) => e.kind === "frame").length, 2);
  assert.equal(state.nextIndex, 4);
  assert.deepEqual([...state.pending.keys()], [3]);
});

test("a superseded answer keeps the shown curves; the newest answer's replace them", () => {
  const start = opened();
  const updated = (index: number, superseded: boolean, y: number) =>
    ({ kind: "server", at: 40 + index, event: create(ServerEventSchema, { event: { case: "updated", value: { eventIndex: BigInt(index), superseded, ...(superseded ? {} : { front: curves(View.FRONT, y), previewJpeg: new Uint8Array([9]) }) } } }) }) as Action;
  const [a, effects] = run(start, [{ kind: "undo", at: 1 }, { kind: "redo", at: 2 }, updated(1, true, 0)]);
  assert.equal(a.lastAnswer, "superseded");
  assert.deepEqual(a.front?.curves[0].xy, start.front?.curves[0].xy);
  assert.equal(a.roundTripMs, 40);
  const [b, more] = run(a, [updated(2, false, 300)]);
  assert.equal(b.front?.curves[0].xy[1], 300);
  assert.deepEqual(b.side, start.side, "an answer without side curves keeps them");
  assert.equal(b.roundTripMs, 40);
  assert.equal(b.pending.size, 0);
  assert.deepEqual([...effects, ...more].filter((e) => e.kind === "decodePreview").map((e) => e.kind === "decodePreview" && e.eventIndex), [2]);
  // A late decode of an older frame does not replace the newer one.
  const image = (n: number) => ({ n }) as unknown as ImageBitmap;
  const [c] = run(b, [{ kind: "preview", image: image(2), eventIndex: 2 }, { kind: "preview", image: image(1), eventIndex: 1 }]);
  assert.equal(c.preview?.eventIndex, 2);
});

test("a refused view switch puts the view back and names the event", () => {
  const [state, effects] = run(opened(), [
    { kind: "view", view: View.SIDE, at: 0 },
    { kind: "server", at: 5, event: create(ServerEventSchema, { event: { case: "refused", value: { eventIndex: 1n, code: 6, message: "no" } } }) },
  ]);
  assert.deepEqual(cases(sent(effects)), ["setView"]);
  assert.equal(state.view, View.FRONT);
  assert.equal(state.connection, "open", "the session stays usable");
  assert.deepEqual(state.refusal, { eventIndex: 1, code: "BAD_EVENT", message: "no" });
  assert.match(state.error ?? "", /refused event 1 \(BAD_EVENT\): no/);
});

test("nothing is sent before Opened, nor view switches inside a stroke", () => {
  const [before] = run(initial(box, 1), [{ kind: "photo", photo, saved: null }]);
  const [, none] = run(before, [{ kind: "penDown", sample: s(1, 1) }, { kind: "undo", at: 0 }]);
  assert.deepEqual(sent(none), []);
  const [, effects] = run(opened(), [{ kind: "penDown", sample: s(1, 1) }, { kind: "view", view: View.SIDE, at: 0 }, { kind: "undo", at: 0 }]);
  assert.deepEqual(cases(sent(effects)), ["strokeBegin"]);
});

test("the preview is the photo, capped at a megapixel and 2048 px", () => {
  assert.deepEqual(previewSize({ width: 910, height: 1137 }), { width: 895, height: 1118 });
  assert.deepEqual(previewSize({ width: 640, height: 480 }), { width: 640, height: 480 });
  assert.deepEqual(previewSize({ width: 8000, height: 4000 }), { width: 1414, height: 707 });
  assert.deepEqual(previewSize({ width: 4000, height: 200 }), { width: 2048, height: 102 });
});

const near = (a: number, b: number, what: string) => assert.ok(Math.abs(a - b) < 1e-6, `${what}: ${a} vs ${b}`);
const faces = [
  { x: 100, y: 100, width: 300, height: 300, score: 1 },
  { x: 600, y: 150, width: 120, height: 120, score: 1 },
];
const openedOn = (faceIndex: number) =>
  ({ kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), faces, faceIndex } } }) }) as Action;
/** A photo with these two faces (photo pixels) opened: face 0's session. */
function groupOpened(): State {
  return run(initial(box, 2), [{ kind: "photo", photo, saved: null }, openedOn(0)])[0];
}
/** The group photo with face `index` chosen by a tap on it. */
function groupChosen(index: number): State {
  const f = faces[index];
  const [state] = run(groupOpened(), [{ kind: "tap", at: { x: f.x + f.width / 2, y: f.y + f.height / 2 } }, ...(index > 0 ? [openedOn(index)] : [])]);
  return state;
}

test("a group photo stays whole until a face is chosen; the chosen face is zoomed to, its box centred, filling most of the canvas", () => {
  const whole = groupOpened();
  // 910×1137 in 700×800: height-bound, centred across.
  near(whole.camera.scale, 800 / 1137, "the whole photo fits");
  near(toCanvas(whole.camera, { x: 455, y: 0 }).x, 350, "centred");
  assert.ok(whole.choosing);
  assert.match(whole.message, /2 faces: tap one/);
  for (const index of [0, 1]) {
    const state = groupChosen(index);
    const face = faces[index];
    assert.equal(state.faceIndex, index);
    assert.ok(!state.choosing);
    const centre = toCanvas(state.camera, { x: face.x + face.width / 2, y: face.y + face.height / 2 });
    near(centre.x, box.width / 2, `face ${index} centred across`);
    near(centre.y, box.height / 2, `face ${index} centred down`);
    near((face.width * state.camera.scale) / box.width, FACE_FILL, `face ${index}'s box fills ${FACE_FILL} of the canvas`);
  }
  // One face: zoomed to at once.
  const [single] = run(initial(box, 2), [
    { kind: "photo", photo, saved: null },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", faces: [faces[0]] } } }) },
  ]);
  assert.ok(!single.choosing);
  near((300 * single.camera.scale) / box.width, FACE_FILL, "a lone face fills the canvas");
  // The pen put down on the open face while choosing chooses it, and draws nothing.
  const [penned, effects] = run(groupOpened(), [{ kind: "penDown", sample: s(200, 200) }]);
  assert.deepEqual(sent(effects), []);
  assert.deepEqual(penned.camera, groupChosen(0).camera);
});

test("zoom keeps the photo point under the pointer; pan follows the hand; fit goes back", () => {
  const start = groupChosen(0);
  const at = { x: 123, y: 456 };
  const under = toPhoto(start.camera, at);
  const [zoomed] = run(start, [{ kind: "zoom", factor: 2, at }]);
  near(zoomed.camera.scale, 2 * start.camera.scale, "twice the scale");
  near(toPhoto(zoomed.camera, at).x, under.x, "same point under the pointer (x)");
  near(toPhoto(zoomed.camera, at).y, under.y, "same point under the pointer (y)");
  const [panned] = run(zoomed, [{ kind: "pan", dx: 30, dy: -20 }]);
  const moved = toCanvas(panned.camera, under);
  near(moved.x, at.x + 30, "the photo moved with the hand (x)");
  near(moved.y, at.y - 20, "the photo moved with the hand (y)");
  const [deep] = run(start, Array.from({ length: 40 }, () => ({ kind: "zoom", factor: 2, at }) as Action));
  near(deep.camera.scale, MAX_SCALE, "zoom stops at its deepest");
  const [whole] = run(panned, [{ kind: "fit", to: "photo" }]);
  near(whole.camera.scale, 800 / 1137, "fit photo");
  const [face] = run(whole, [{ kind: "fit", to: "face" }]);
  assert.deepEqual(face.camera, start.camera, "fit face");
  // A resize keeps a fit; once zoomed or panned, it keeps the canvas's centre.
  const wide = { width: 1000, height: 500 };
  const [refit] = run(face, [{ kind: "resize", box: wide, dpr: 2 }]);
  near((300 * refit.camera.scale) / wide.height, FACE_FILL, "the face refitted to the new canvas");
  const centre = toPhoto(panned.camera, { x: box.width / 2, y: box.height / 2 });
  const [kept] = run(panned, [{ kind: "resize", box: wide, dpr: 2 }]);
  near(kept.camera.scale, panned.camera.scale, "the zoom kept");
  near(toPhoto(kept.camera, { x: wide.width / 2, y: wide.height / 2 }).x, centre.x, "the centre kept");
});

test("the photo cannot be panned off the canvas, nor moved while a stroke is drawn", () => {
  const start = groupChosen(0);
  const [far] = run(start, [{ kind: "pan", dx: 1e6, dy: -1e6 }]);
  // A quarter of the canvas still shows the photo each way.
  const topLeft = toCanvas(far.camera, { x: 0, y: 0 });
  const bottomRight = toCanvas(far.camera, { x: 910, y: 1137 });
  near(box.width - topLeft.x, box.width / 4, "the photo's left edge three quarters across");
  near(bottomRight.y, box.height / 4, "its bottom edge a quarter down");
  const [drawing] = run(start, [{ kind: "penDown", sample: s(200, 200) }, { kind: "zoom", factor: 3, at: { x: 10, y: 10 } }, { kind: "pan", dx: 50, dy: 50 }]);
  assert.deepEqual(drawing.camera, start.camera, "a palm's touch moves nothing under the pen");
});

test("the pen's eraser end erases whatever the tool; a tap on another face opens it, on its own does nothing", () => {
  const [, erase] = run(groupChosen(0), [{ kind: "penDown", sample: s(200, 200), eraser: true }]);
  const begin = sent(erase)[0].event.event;
  assert.ok(begin.case === "strokeBegin" && begin.value.tool === Tool.ERASE);
  const [, own] = run(groupChosen(0), [{ kind: "tap", at: { x: 200, y: 200 } }]);
  assert.deepEqual(own, []);
  const [next, effects] = run(groupChosen(0), [{ kind: "tap", at: { x: 650, y: 200 } }]);
  const attach = effects.find((e) => e.kind === "attach");
  assert.ok(attach && attach.kind === "attach" && attach.event.event.case === "open" && attach.event.event.value.faceIndex === 1);
  assert.equal(next.faceIndex, 1);
});

const updated = (index: number) => ({ kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "updated", value: { eventIndex: BigInt(index), front: curves(View.FRONT, 100) } } }) }) as Action;
const refused = (index: number, message: string) =>
  ({ kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "refused", value: { eventIndex: BigInt(index), code: 6, message } } }) }) as Action;
const mouths = (effects: Effect[]) => sent(effects).flatMap((n) => (n.event.event.case === "mouthTemplate" ? [n.event.event.value.id] : []));
/** One pen stroke through `pts`, as input.ts dispatches it. */
const penStroke = (pts: [number, number][]): Action[] => [
  { kind: "penDown", sample: s(...pts[0]) },
  { kind: "penMove", samples: pts.slice(1).map((p) => s(...p)) },
  { kind: "frame" },
  { kind: "penUp", samples: [], at: 0 },
];

test("a mouth template is an event of the stream; a refused one puts the menu back, undo leaves it", () => {
  const [a, effects] = run(opened(), [{ kind: "mouth", id: "obama", at: 0 }, { kind: "mouth", id: "obama", at: 0 }]);
  const events = sent(effects);
  assert.deepEqual(events.map((n) => n.index), [1], "the same choice again sends nothing");
  assert.deepEqual(mouths(effects), ["obama"]);
  assert.equal(a.mouth, "obama");
  const [b, more] = run(a, [updated(1), { kind: "undo", at: 0 }, updated(2), { kind: "mouth", id: "moon", at: 0 }, refused(3, "no mouth template \"moon\"")]);
  assert.deepEqual(cases(sent(more)), ["undo", "mouthTemplate"]);
  assert.equal(b.mouth, "obama", "the refused template left the session's own");
  assert.equal(b.pending.size, 0);
  assert.deepEqual(b.refusal, { eventIndex: 3, code: "BAD_EVENT", message: 'no mouth template "moon"' });
  assert.match(b.error ?? "", /refused event 3 \(BAD_EVENT\)/);
  const [c, none] = run(b, [{ kind: "mouth", id: "", at: 0 }]);
  assert.deepEqual(mouths(none), [""], "none is the empty id");
  assert.equal(c.mouth, "");
});

test("a resumed session's view, mouth and ear come back with its Opened", () => {
  const ear = { traced: [{ x: 300, y: 200 }, { x: 305, y: 260 }], redrawn: [{ x: 292, y: 198 }, { x: 296, y: 262 }] };
  const value = { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), side: curves(View.SIDE, 50), faces: [{}], view: View.SIDE, mouthTemplate: "obama", ear };
  const [state] = run(initial(box, 2), [
    { kind: "photo", photo, saved: { sessionId: "ab", token: "cd" } },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value } }) },
  ]);
  assert.equal(state.view, View.SIDE);
  assert.equal(state.mouth, "obama");
  assert.deepEqual(state.ear, ear);
  const [fresh] = run(opened(), []);
  assert.deepEqual([fresh.view, fresh.mouth, fresh.ear], [View.FRONT, "", null], "a new session's defaults");
});

test("the ear tool: two strokes make one EarEdit in photo pixels, decimated, and no stroke events", () => {
  // 500 samples along the traced outline, one of them off the photo (910×1137).
  const traced: [number, number][] = Array.from({ length: 500 }, (_, k) => [300 + Math.sin(k / 80) * 10, 300 + k * 0.24]);
  traced[250] = [-5, 2000];
  const [a, first] = run(opened(), [{ kind: "tool", tool: "ear" }, ...penStroke(traced)]);
  assert.deepEqual(first, [], "tracing sends nothing and asks for no frame");
  assert.equal(a.earTraced?.length, 200);
  assert.deepEqual(a.earTraced?.[0], { x: 300, y: 300 });
  assert.deepEqual(a.earTraced?.[199], { x: traced[499][0], y: traced[499][1] });
  assert.ok(a.earTraced?.every((p) => p.x >= 0 && p.x <= 910 && p.y >= 0 && p.y <= 1137), "clamped into the photo");
  const [b, second] = run(a, penStroke([[320, 300], [330, 360], [320, 420]]));
  const events = sent(second);
  assert.deepEqual(events.map((n) => n.index), [1], "the first event after Open");
  const edit = events[0].event.event;
  assert.ok(edit.case === "earEdit");
  assert.deepEqual(edit.value.traced.map((p) => [p.x, p.y]), a.earTraced?.map((p) => [p.x, p.y]));
  assert.deepEqual(edit.value.redrawn.map((p) => [p.x, p.y]), [[320, 300], [330, 360], [320, 420]]);
  assert.equal(b.earTraced, null);
  assert.deepEqual(b.ear?.redrawn.length, 3);
  assert.equal(b.nextIndex, 2);

  // A refused ear edit puts the session's own back; "clear ear" sends an empty one.
  const [c] = run(b, [updated(1), ...penStroke([[10, 10], [20, 20]]), ...penStroke([[30, 30], [40, 40]]), refused(2, "ear edit: bad")]);
  assert.deepEqual(c.ear, b.ear);
  assert.equal(c.refusal?.eventIndex, 2);
  const [d, clear] = run(c, [{ kind: "clearEar", at: 0 }]);
  const cleared = sent(clear)[0].event.event;
  assert.ok(cleared.case === "earEdit");
  assert.deepEqual([cleared.value.traced.length, cleared.value.redrawn.length], [0, 0]);
  assert.equal(d.ear, null);
  const [, again] = run(d, [...penStroke([[10, 10], [20, 20]]), { kind: "clearEar", at: 0 }]);
  assert.deepEqual(sent(again), [], "a traced outline alone is cleared on the page");
});

test("the ear tool ignores taps and the side view", () => {
  const [a, effects] = run(opened(), [{ kind: "tool", tool: "ear" }, ...penStroke([[5, 5], [5, 5]])]);
  assert.equal(a.earTraced, null, "a tap is not an outline");
  const [b, more] = run({ ...a, view: View.SIDE }, penStroke([[5, 5], [50, 50]]));
  assert.equal(b.earTraced, null);
  assert.equal(b.stroke, null);
  assert.deepEqual([...effects, ...more], []);
});

test("decimation keeps the ends and at most max points, dropping repeats", () => {
  const pts = Array.from({ length: 1001 }, (_, k) => ({ x: k, y: -k }));
  const d = decimate(pts, 200);
  assert.equal(d.length, 200);
  assert.deepEqual([d[0], d[199]], [pts[0], pts[1000]]);
  assert.ok(d.every((p, k) => k === 0 || p.x > d[k - 1].x), "in order, no point twice");
  assert.deepEqual(decimate([{ x: 1, y: 1 }, { x: 1, y: 1 }, { x: 2, y: 1 }, { x: 1, y: 1 }], 200), [{ x: 1, y: 1 }, { x: 2, y: 1 }, { x: 1, y: 1 }]);
});

test("in a group photo the pen put down on another face's box opens that face, and draws on its own", () => {
  const group = groupChosen(0);
  // On the open face, once chosen: a stroke.
  const [, own] = run(group, [{ kind: "penDown", sample: s(200, 200) }]);
  assert.deepEqual(cases(sent(own)), ["strokeBegin"]);
  // On the other face: no stroke; the session left is ended (End, numbered
  // after what it was sent, before the new stream) and one opened on face 1.
  const [next, effects] = run(group, [{ kind: "penDown", sample: s(650, 200) }]);
  assert.deepEqual(cases(sent(effects)), ["end"]);
  assert.deepEqual(sent(effects).map((n) => n.index), [group.nextIndex]);
  assert.deepEqual(effects.map((e) => e.kind), ["send", "attach"]);
  const attach = effects.find((e) => e.kind === "attach");
  assert.ok(attach && attach.kind === "attach" && attach.event.event.case === "open");
  assert.equal(attach.event.event.value.faceIndex, 1);
  assert.equal(next.faceIndex, 1);
  assert.equal(faceAt(group, s(50, 50)), null, "outside every box");
});

test("a reload takes up the saved session, and opens a new one if it is gone", () => {
  const saved = { sessionId: "ab", token: "cd" };
  const [resuming, effects] = run(initial(box, 2), [{ kind: "photo", photo, saved }]);
  const attach = effects.find((e) => e.kind === "attach");
  assert.ok(attach && attach.kind === "attach" && attach.event.event.case === "resume");
  assert.deepEqual([attach.event.event.value.sessionId, attach.event.event.value.token], ["ab", "cd"]);
  assert.ok(resuming.resuming);
  // Taken up: its face and curves as the daemon has them, saved again.
  const opened = create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), faces: [{}, {}], faceIndex: 1, edits: 3n } } });
  const [open, after] = run(resuming, [{ kind: "server", at: 0, event: opened }]);
  assert.equal(open.connection, "open");
  assert.equal(open.faceIndex, 1);
  assert.deepEqual(after.filter((e) => e.kind === "save"), [{ kind: "save", saved }]);
  // Gone: the Resume refused, the saved session forgotten, a new one opened.
  const gone = create(ServerEventSchema, { event: { case: "refused", value: { eventIndex: 0n, message: "no such session" } } });
  const [fresh, next] = run(resuming, [{ kind: "server", at: 0, event: gone }]);
  assert.deepEqual(next.filter((e) => e.kind === "save"), [{ kind: "save", saved: null }]);
  const reopen = next.find((e) => e.kind === "attach");
  assert.ok(reopen && reopen.kind === "attach" && reopen.event.event.case === "open");
  assert.equal(fresh.connection, "opening");
  assert.ok(!fresh.resuming);
});

test("with WebGL 2 the page asks for the warp field and keeps the newest; a photo over its textures gets JPEG", () => {
  const kind = (effects: Effect[]) => {
    const attach = effects.find((e) => e.kind === "attach");
    assert.ok(attach && attach.kind === "attach" && attach.event.event.case === "open");
    return attach.event.event.value.previewKind;
  };
  const [gl, effects] = run(initial(box, 2, 8192), [{ kind: "photo", photo, saved: null }]);
  assert.equal(kind(effects), PreviewKind.WARP_FIELD);
  assert.ok(drawsWarp(gl));
  const warp = (columns: number) => ({ x0: 0, y0: 0, x1: 100, y1: 100, columns, rows: 2, displacement: new Array(4 * columns).fill(0) });
  const [open] = run(gl, [
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", faces: [{}], warp: warp(2) } } }) },
  ]);
  assert.equal(open.warp?.eventIndex, 0);
  const [edited] = run(open, [
    { kind: "undo", at: 0 },
    { kind: "server", at: 1, event: create(ServerEventSchema, { event: { case: "updated", value: { eventIndex: 1n, front: curves(View.FRONT, 100), warp: warp(3) } } }) },
    { kind: "redo", at: 2 },
    { kind: "server", at: 3, event: create(ServerEventSchema, { event: { case: "updated", value: { eventIndex: 2n, superseded: true } } }) },
  ]);
  assert.deepEqual([edited.warp?.eventIndex, edited.warp?.field.columns], [1, 3], "a superseded answer keeps the warp shown");
  const [small, jpeg] = run(initial(box, 2, 1024), [{ kind: "photo", photo, saved: null }]);
  assert.equal(kind(jpeg), PreviewKind.JPEG, "1137 px is over a 1024-px texture");
  assert.ok(!drawsWarp(small));
  const [, none] = run(initial(box, 2), [{ kind: "photo", photo, saved: null }]);
  assert.equal(kind(none), PreviewKind.JPEG, "no WebGL 2");
});

test("a refused stroke stays where it was; the result opens large beside the photo; before shows the photo as it was", () => {
  const start = opened();
  const [refusedState] = run(start, [...penStroke([[10, 10], [30, 12], [50, 15]]), refused(3, "no curve there")]);
  assert.deepEqual(refusedState.refusedStroke?.points, [{ x: 10, y: 10 }, { x: 30, y: 12 }, { x: 50, y: 15 }]);
  assert.equal(refusedState.refusedStroke?.view, View.FRONT);
  const [next] = run(refusedState, [{ kind: "penDown", sample: s(200, 200) }, { kind: "penUp", samples: [], at: 0 }]);
  assert.equal(next.refusedStroke, null, "the next stroke clears it");
  // before: held, then let go; not over the result.
  const [held] = run(start, [{ kind: "before", on: true }]);
  assert.ok(held.before);
  const [letGo] = run(held, [{ kind: "before", on: false }]);
  assert.ok(!letGo.before);
  // create → done: the result is shown, split in the middle; the pen moves the split.
  const picture = { kind: "synthDone", url: "blob:x", image: {} as ImageBitmap, size: { width: 910, height: 1137 }, totalMs: 200, meshUrl: "blob:m" } as Action;
  const [shown, effects] = run(start, [{ kind: "create" }, picture]);
  assert.deepEqual(effects.map((e) => e.kind), ["synthesize"]);
  assert.equal(shown.showing, "result");
  assert.equal(shown.split, 0.5);
  const at = toPhoto(shown.camera, { x: box.width / 4, y: 100 });
  const [moved, none] = run(shown, [{ kind: "penDown", sample: s(at.x, at.y) }, { kind: "penMove", samples: [s(at.x, at.y)] }, { kind: "penUp", samples: [], at: 0 }]);
  near(moved.split, 0.25, "the split follows the pen");
  assert.deepEqual(sent(none), [], "no stroke on the result");
  const [notOver] = run(moved, [{ kind: "before", on: true }]);
  assert.ok(!notOver.before, "the result already shows the photo beside it");
  const [back] = run(moved, [{ kind: "show", what: "sketch" }]);
  assert.equal(back.showing, "sketch");
  const [jpeg] = [run(moved, [{ kind: "downloadJpeg" }])[1]];
  assert.deepEqual(jpeg.map((e) => e.kind), ["saveJpeg"]);
  const [noResult] = run(start, [{ kind: "show", what: "result" }]);
  assert.equal(noResult.showing, "sketch", "no picture yet: nothing to show");
});

test("the 3D view opens where the page has the mesh, turns with a drag, and a view button goes back", () => {
  const start = opened();
  const [none] = run(start, [{ kind: "show", what: "turn" }]);
  assert.equal(none.showing, "sketch", "no mesh: no 3D view");
  const withMesh = { ...start, faceMesh: { photoXyz: [0, 0, 0], triangles: [], axes: [], centre: [] } as never, meshXyz: [0, 0, 0] };
  const [turn] = run(withMesh, [{ kind: "show", what: "turn" }]);
  assert.equal(turn.showing, "turn");
  const a = toPhoto(turn.camera, { x: 100, y: 100 });
  const b = toPhoto(turn.camera, { x: 150, y: 80 });
  const [dragged, effects] = run(turn, [{ kind: "penDown", sample: s(a.x, a.y) }, { kind: "penMove", samples: [s(b.x, b.y)] }, { kind: "penUp", samples: [], at: 0 }]);
  near(dragged.orbit.yaw, turn.orbit.yaw + 50 * 0.01, "yaw follows the drag across");
  near(dragged.orbit.pitch, -20 * 0.01, "pitch follows it down");
  assert.deepEqual(sent(effects), [], "turning sends nothing");
  const [back] = run(dragged, [{ kind: "view", view: View.FRONT, at: 0 }]);
  assert.equal(back.showing, "sketch");
});

test("auto is one event of the stream at the strength picked; out of range, nothing is sent", () => {
  const [state, effects] = run(opened(), [{ kind: "auto", strength: 0.6, at: 0 }, { kind: "auto", strength: 3, at: 0 }]);
  const events = sent(effects);
  assert.deepEqual(cases(events), ["auto"]);
  const e = events[0].event.event;
  assert.ok(e.case === "auto" && e.value.strength === 0.6);
  assert.deepEqual([...state.pending.keys()], [1]);
});

test("without WebGL the JPEG previews follow the camera: asked for what the canvas shows once it stops, each drawn over its own region", () => {
  const face = { x: 300, y: 350, width: 300, height: 380 };
  const [state, effects] = run(initial(box, 2), [
    { kind: "photo", photo, saved: null },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), faces: [face] } } }) },
  ]);
  assert.ok(!drawsWarp(state));
  // Opened, the face is zoomed to: one wait, no SetPreview yet.
  assert.deepEqual(effects.filter((e) => e.kind === "settlePreview").length, 1);
  assert.deepEqual(sent(effects), []);
  const [asked, askedEffects] = run(state, [{ kind: "previewSettled" }]);
  const events = sent(askedEffects);
  assert.deepEqual(cases(events), ["setPreview"]);
  const set = events[0].event.event.value;
  assert.ok(set && "region" in set && set.region && set.size);
  const { x0, y0, x1, y1 } = set.region;
  // The canvas's part of the photo: around the face, inside the photo.
  assert.ok(x0 <= face.x && y0 <= face.y && x1 >= face.x + face.width && y1 >= face.y + face.height, `${x0} ${y0} ${x1} ${y1}`);
  assert.ok(x0 >= 0 && y0 >= 0 && x1 <= photo.size.width && y1 <= photo.size.height);
  assert.ok(x1 - x0 < photo.size.width, "not the whole photo");
  // At the canvas's device pixels, capped at a megapixel, aspect kept.
  assert.ok(set.size.width * set.size.height <= 1_000_000);
  const aspect = set.size.width / set.size.height / ((x1 - x0) / (y1 - y0));
  assert.ok(Math.abs(aspect - 1) < 0.01, `aspect ${aspect}`);
  // The same view again asks for nothing; a zoom waits, then asks anew.
  assert.deepEqual(sent(run(asked, [{ kind: "previewSettled" }])[1]), []);
  const [zoomed, zoomEffects] = run(asked, [{ kind: "zoom", factor: 2, at: { x: 350, y: 400 } }]);
  assert.deepEqual(zoomEffects.map((e) => e.kind), ["settlePreview"]);
  const again = sent(run(zoomed, [{ kind: "previewSettled" }])[1]);
  assert.deepEqual(cases(again), ["setPreview"]);
  // A preview answering an edit before the SetPreview is of the whole
  // photo; the SetPreview's own answer and later ones are of its region.
  const index = events[0].index;
  const [before] = run(asked, [{ kind: "preview", image: {} as ImageBitmap, eventIndex: index - 1 }]);
  assert.equal(before.preview?.region, null);
  const [after] = run(before, [{ kind: "preview", image: {} as ImageBitmap, eventIndex: index }]);
  assert.deepEqual(after.preview?.region, { x: x0, y: y0, width: x1 - x0, height: y1 - y0 });
  // With WebGL the page draws the warp itself: no SetPreview.
  const [gl, glEffects] = run(initial(box, 2, 8192), [
    { kind: "photo", photo, saved: null },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", faces: [face] } } }) },
    { kind: "previewSettled" },
  ]);
  assert.ok(drawsWarp(gl));
  assert.deepEqual([glEffects.filter((e) => e.kind === "settlePreview").length, sent(glEffects).length], [0, 0]);
});

test("the mouth the synthesis will fill is shown open: it follows each answer, a superseded one keeps it", () => {
  const start = opened();
  assert.equal(start.mouthFilled, false);
  const answer = (index: number, value: object) =>
    ({ kind: "server", at: index, event: create(ServerEventSchema, { event: { case: "updated", value: { eventIndex: BigInt(index), ...value } } }) }) as Action;
  const [open] = run(start, [{ kind: "undo", at: 0 }, answer(1, { front: curves(View.FRONT, 100), mouthFilled: true })]);
  assert.equal(open.mouthFilled, true);
  const [kept] = run(open, [{ kind: "redo", at: 1 }, answer(2, { superseded: true })]);
  assert.equal(kept.mouthFilled, true, "the newer answer carries it");
  const [closed] = run(kept, [{ kind: "undo", at: 2 }, answer(3, { front: curves(View.FRONT, 100) })]);
  assert.equal(closed.mouthFilled, false);
});

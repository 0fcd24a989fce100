// The reducer alone (node --test, bundled by esbuild): event numbering, move
// batching, which answer's curves show, refusals, the preview size.

import assert from "node:assert/strict";
import { test } from "node:test";
import { create } from "@bufbuild/protobuf";
import { ServerEventSchema, Tool, View, type ClientEvent } from "../src/gen/caricshop/v1/caricshop_pb";
import { type Action, type Effect, type State, fit, initial, previewSize, reduce } from "../src/state";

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
    { kind: "photo", photo },
    { kind: "server", at: 0, event: create(ServerEventSchema, { event: { case: "opened", value: { sessionId: "ab", token: "cd", front: curves(View.FRONT, 100), side: curves(View.SIDE, 50), faces: [{}] } } }) },
  ]);
  const attach = effects.find((e) => e.kind === "attach");
  assert.ok(attach && attach.kind === "attach");
  const open = attach.event.event;
  assert.equal(open.case, "open");
  assert.deepEqual(open.value.previewSize && { w: open.value.previewSize.width, h: open.value.previewSize.height }, { w: 910, h: 1137 });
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
  const [before] = run(initial(box, 1), [{ kind: "photo", photo }]);
  const [, none] = run(before, [{ kind: "penDown", sample: s(1, 1) }, { kind: "undo", at: 0 }]);
  assert.deepEqual(sent(none), []);
  const [, effects] = run(opened(), [{ kind: "penDown", sample: s(1, 1) }, { kind: "view", view: View.SIDE, at: 0 }, { kind: "undo", at: 0 }]);
  assert.deepEqual(cases(sent(effects)), ["strokeBegin"]);
});

test("the preview is the canvas in device pixels, capped by the photo and 2048", () => {
  assert.deepEqual(fit({ width: 910, height: 1137 }, { width: 700, height: 800 }), { width: 640, height: 800 });
  assert.deepEqual(previewSize({ width: 910, height: 1137 }, { width: 700, height: 800 }, 1), { width: 640, height: 800 });
  assert.deepEqual(previewSize({ width: 910, height: 1137 }, { width: 700, height: 800 }, 2), { width: 910, height: 1137 });
  assert.deepEqual(previewSize({ width: 8000, height: 4000 }, { width: 3000, height: 3000 }, 2), { width: 2048, height: 1024 });
});

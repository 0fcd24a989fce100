// Input becomes actions: Pointer Events on the canvas (pen, touch or mouse,
// with their coalesced samples), the buttons and the keyboard.

import { Tool, View } from "./gen/caricshop/v1/caricshop_pb";
import { type Camera, type Point, toPhoto } from "./camera";
import type { Action, Sample } from "./state";
import type { Dom } from "./view";

type Dispatch = (action: Action) => void;

/** A touch that moves less than this (CSS px) is a tap. */
const TAP_SLOP = 8;
/** How much one wheel notch zooms (a line of `deltaMode` 1 is ~20 px). */
const WHEEL_ZOOM = 0.002;
/** Pointer Events' eraser button (a pen's eraser end). */
const ERASER_BUTTON = 5;
const ERASER_BUTTONS = 32;

/** Keeps `e`'s pointer on `el` until it lifts, where the browser knows the
 * pointer (a synthetic event's is not: it is simply not captured). */
function capture(el: Element, e: PointerEvent): void {
  try {
    el.setPointerCapture(e.pointerId);
  } catch {
    // NotFoundError: no active pointer with that id.
  }
}

/** Wires the page's inputs to `dispatch`; `camera` maps the canvas to photo
 * pixels at each event. The pen (and the mouse) draws; touch pans and
 * zooms, so a palm resting on the screen draws nothing; the wheel zooms
 * about the pointer; space, or the middle button, held pans with the pen
 * or the mouse. */
export function listen(d: Dom, camera: () => Camera | null, dispatch: Dispatch, file: HTMLInputElement): void {
  // The pen drawing the stroke: a second finger or pen is ignored.
  let pointer: number | null = null;
  let lastT = 0;
  // Pointers panning (a pen or mouse with space or the middle button) and
  // the touches on the canvas: canvas CSS px, where each was last.
  const panning = new Map<number, Point>();
  const touches = new Map<number, Point & { start: Point; moved: boolean }>();
  let space = false;

  const onCanvas = (e: { clientX: number; clientY: number }): Point => {
    const rect = d.canvas.getBoundingClientRect();
    return { x: e.clientX - rect.left, y: e.clientY - rect.top };
  };
  const sample = (e: PointerEvent): Sample | null => {
    const cam = camera();
    if (!cam) return null;
    const p = toPhoto(cam, onCanvas(e));
    // Times must not go backwards within a stroke.
    lastT = Math.max(lastT, e.timeStamp);
    return { x: p.x, y: p.y, pressure: e.pointerType === "mouse" ? 0.5 : e.pressure, tMs: lastT };
  };
  const samples = (e: PointerEvent): Sample[] => {
    const events = e.getCoalescedEvents?.() ?? [];
    return (events.length > 0 ? events : [e]).map(sample).filter((s): s is Sample => s !== null);
  };

  /** One finger pans; two pan by their midpoint and zoom by their spread. */
  const touchMoved = (e: PointerEvent) => {
    const was = touches.get(e.pointerId);
    if (!was) return;
    const at = onCanvas(e);
    const moved = was.moved || Math.hypot(at.x - was.start.x, at.y - was.start.y) > TAP_SLOP;
    const [a, b] = [...touches.values()];
    if (touches.size === 1) dispatch({ kind: "pan", dx: at.x - was.x, dy: at.y - was.y });
    else if (touches.size === 2) {
      const other = a === was ? b : a;
      const mid0 = { x: (was.x + other.x) / 2, y: (was.y + other.y) / 2 };
      const mid1 = { x: (at.x + other.x) / 2, y: (at.y + other.y) / 2 };
      const spread0 = Math.hypot(was.x - other.x, was.y - other.y);
      const spread1 = Math.hypot(at.x - other.x, at.y - other.y);
      if (spread0 > 0 && spread1 > 0) dispatch({ kind: "zoom", factor: spread1 / spread0, at: mid1 });
      dispatch({ kind: "pan", dx: mid1.x - mid0.x, dy: mid1.y - mid0.y });
    }
    touches.set(e.pointerId, { ...at, start: was.start, moved });
  };

  d.canvas.addEventListener("pointerdown", (e) => {
    if (e.pointerType === "touch") {
      const at = onCanvas(e);
      touches.set(e.pointerId, { ...at, start: at, moved: touches.size > 0 });
      // A second finger makes the first one's touch a gesture, not a tap.
      for (const [id, t] of touches) touches.set(id, { ...t, moved: t.moved || touches.size > 1 });
      capture(d.canvas, e);
      e.preventDefault();
      return;
    }
    const eraser = e.button === ERASER_BUTTON || (e.buttons & ERASER_BUTTONS) !== 0;
    if (e.button === 1 || (space && e.button === 0)) {
      panning.set(e.pointerId, onCanvas(e));
      capture(d.canvas, e);
      e.preventDefault();
      return;
    }
    if (pointer !== null || (e.button > 0 && !eraser)) return;
    const s = sample(e);
    if (!s) return;
    pointer = e.pointerId;
    capture(d.canvas, e);
    e.preventDefault();
    dispatch({ kind: "penDown", sample: s, eraser });
  });
  d.canvas.addEventListener("pointermove", (e) => {
    const pan = panning.get(e.pointerId);
    if (pan) {
      const at = onCanvas(e);
      panning.set(e.pointerId, at);
      dispatch({ kind: "pan", dx: at.x - pan.x, dy: at.y - pan.y });
      return;
    }
    if (e.pointerType === "touch") return touchMoved(e);
    if (e.pointerId !== pointer) return;
    dispatch({ kind: "penMove", samples: samples(e) });
  });
  const lift = (e: PointerEvent) => {
    if (panning.delete(e.pointerId)) return;
    const touch = touches.get(e.pointerId);
    if (touch) {
      touches.delete(e.pointerId);
      const cam = camera();
      if (!touch.moved && e.type === "pointerup" && cam) dispatch({ kind: "tap", at: toPhoto(cam, onCanvas(e)) });
      return;
    }
    if (e.pointerId !== pointer) return;
    pointer = null;
    // The lift's own position is the last move's: end with what is unsent.
    dispatch({ kind: "penUp", samples: [], at: performance.now() });
  };
  d.canvas.addEventListener("pointerup", lift);
  d.canvas.addEventListener("pointercancel", lift);
  d.canvas.addEventListener(
    "wheel",
    (e) => {
      e.preventDefault();
      const lines = e.deltaMode === WheelEvent.DOM_DELTA_LINE ? 20 : e.deltaMode === WheelEvent.DOM_DELTA_PAGE ? 400 : 1;
      dispatch({ kind: "zoom", factor: Math.exp(-e.deltaY * lines * WHEEL_ZOOM), at: onCanvas(e) });
    },
    { passive: false },
  );

  d.fitFace.addEventListener("click", () => dispatch({ kind: "fit", to: "face" }));
  // "before" is held: the photo as it was while the button is down.
  d.before.addEventListener("pointerdown", (e) => {
    capture(d.before, e);
    dispatch({ kind: "before", on: true });
  });
  for (const up of ["pointerup", "pointercancel"]) d.before.addEventListener(up, () => dispatch({ kind: "before", on: false }));
  d.showResult.addEventListener("click", () => dispatch({ kind: "show", what: d.showResult.getAttribute("aria-pressed") === "true" ? "sketch" : "result" }));
  d.picture.addEventListener("click", () => dispatch({ kind: "show", what: "result" }));
  d.turn.addEventListener("click", () => dispatch({ kind: "show", what: d.turn.getAttribute("aria-pressed") === "true" ? "sketch" : "turn" }));
  d.downloadJpeg.addEventListener("click", () => dispatch({ kind: "downloadJpeg" }));
  d.downloadGlb.addEventListener("click", () => dispatch({ kind: "downloadGlb" }));
  d.fitPhoto.addEventListener("click", () => dispatch({ kind: "fit", to: "photo" }));
  d.draw.addEventListener("click", () => dispatch({ kind: "tool", tool: Tool.DRAW }));
  d.erase.addEventListener("click", () => dispatch({ kind: "tool", tool: Tool.ERASE }));
  d.ear.addEventListener("click", () => dispatch({ kind: "tool", tool: "ear" }));
  d.clearEar.addEventListener("click", () => dispatch({ kind: "clearEar", at: performance.now() }));
  d.mouth.addEventListener("change", () => dispatch({ kind: "mouth", id: d.mouth.value, at: performance.now() }));
  d.front.addEventListener("click", () => dispatch({ kind: "view", view: View.FRONT, at: performance.now() }));
  d.side.addEventListener("click", () => dispatch({ kind: "view", view: View.SIDE, at: performance.now() }));
  d.undo.addEventListener("click", () => dispatch({ kind: "undo", at: performance.now() }));
  d.auto.addEventListener("click", () => dispatch({ kind: "auto", strength: Number(d.autoStrength.value), at: performance.now() }));
  d.redo.addEventListener("click", () => dispatch({ kind: "redo", at: performance.now() }));
  d.create.addEventListener("click", () => dispatch({ kind: "create" }));
  d.faces.addEventListener("change", () => dispatch({ kind: "face", index: Number(d.faces.value) }));
  file.addEventListener("change", () => {
    const picked = file.files?.[0];
    if (picked) dispatch({ kind: "pickPhoto", file: picked });
  });

  document.addEventListener("keyup", (e) => {
    if (e.key === " ") space = false;
    if (e.key === "\\") dispatch({ kind: "before", on: false });
  });
  window.addEventListener("blur", () => {
    space = false;
  });
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    const key = e.key.toLowerCase();
    const centre = { x: d.canvas.clientWidth / 2, y: d.canvas.clientHeight / 2 };
    const at = performance.now();
    if ((e.ctrlKey || e.metaKey) && key === "z") dispatch(e.shiftKey ? { kind: "redo", at } : { kind: "undo", at });
    else if ((e.ctrlKey || e.metaKey) && key === "y") dispatch({ kind: "redo", at });
    else if (e.ctrlKey || e.metaKey || e.altKey) return;
    else if (key === "d" || key === "b") dispatch({ kind: "tool", tool: Tool.DRAW });
    else if (key === "\\") dispatch({ kind: "before", on: true });
    else if (key === "r") dispatch({ kind: "show", what: "result" });
    else if (key === "t") dispatch({ kind: "show", what: "turn" });
    else if (key === "escape") dispatch({ kind: "show", what: "sketch" });
    else if (key === "e") dispatch({ kind: "tool", tool: Tool.ERASE });
    else if (key === "a") dispatch({ kind: "tool", tool: "ear" });
    else if (key === "f") dispatch({ kind: "view", view: View.FRONT, at });
    else if (key === "s") dispatch({ kind: "view", view: View.SIDE, at });
    else if (key === "z") dispatch({ kind: "fit", to: "face" });
    else if (key === "0") dispatch({ kind: "fit", to: "photo" });
    else if (key === "+" || key === "=") dispatch({ kind: "zoom", factor: 1.25, at: centre });
    else if (key === "-") dispatch({ kind: "zoom", factor: 0.8, at: centre });
    else if (key === " ") space = true;
    else return;
    e.preventDefault();
  });
}

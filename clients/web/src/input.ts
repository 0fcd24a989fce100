// Input becomes actions: Pointer Events on the canvas (pen, touch or mouse,
// with their coalesced samples), the buttons and the keyboard.

import { Tool, View } from "./gen/caricshop/v1/caricshop_pb";
import { type Action, type Sample, type Size, toPhoto } from "./state";
import type { Dom } from "./view";

type Dispatch = (action: Action) => void;

/** Wires the page's inputs to `dispatch`; `photoSize` maps the canvas to
 * photo pixels at each event (the canvas shows the whole photo frame). */
export function listen(d: Dom, photoSize: () => Size | null, dispatch: Dispatch, file: HTMLInputElement): void {
  // The pen drawing the stroke: a second finger or pen is ignored.
  let pointer: number | null = null;
  let lastT = 0;

  const sample = (e: PointerEvent): Sample | null => {
    const size = photoSize();
    if (!size) return null;
    const p = toPhoto(e.clientX, e.clientY, d.canvas.getBoundingClientRect(), size);
    // Times must not go backwards within a stroke.
    lastT = Math.max(lastT, e.timeStamp);
    return { x: p.x, y: p.y, pressure: e.pointerType === "mouse" ? 0.5 : e.pressure, tMs: lastT };
  };
  const samples = (e: PointerEvent): Sample[] => {
    const events = e.getCoalescedEvents?.() ?? [];
    return (events.length > 0 ? events : [e]).map(sample).filter((s): s is Sample => s !== null);
  };

  d.canvas.addEventListener("pointerdown", (e) => {
    if (pointer !== null || e.button > 0) return;
    const s = sample(e);
    if (!s) return;
    pointer = e.pointerId;
    d.canvas.setPointerCapture(e.pointerId);
    e.preventDefault();
    dispatch({ kind: "penDown", sample: s });
  });
  d.canvas.addEventListener("pointermove", (e) => {
    if (e.pointerId !== pointer) return;
    dispatch({ kind: "penMove", samples: samples(e) });
  });
  const lift = (e: PointerEvent) => {
    if (e.pointerId !== pointer) return;
    pointer = null;
    // The lift's own position is the last move's: end with what is unsent.
    dispatch({ kind: "penUp", samples: [], at: performance.now() });
  };
  d.canvas.addEventListener("pointerup", lift);
  d.canvas.addEventListener("pointercancel", lift);

  d.draw.addEventListener("click", () => dispatch({ kind: "tool", tool: Tool.DRAW }));
  d.erase.addEventListener("click", () => dispatch({ kind: "tool", tool: Tool.ERASE }));
  d.ear.addEventListener("click", () => dispatch({ kind: "tool", tool: "ear" }));
  d.clearEar.addEventListener("click", () => dispatch({ kind: "clearEar", at: performance.now() }));
  d.mouth.addEventListener("change", () => dispatch({ kind: "mouth", id: d.mouth.value, at: performance.now() }));
  d.front.addEventListener("click", () => dispatch({ kind: "view", view: View.FRONT, at: performance.now() }));
  d.side.addEventListener("click", () => dispatch({ kind: "view", view: View.SIDE, at: performance.now() }));
  d.undo.addEventListener("click", () => dispatch({ kind: "undo", at: performance.now() }));
  d.redo.addEventListener("click", () => dispatch({ kind: "redo", at: performance.now() }));
  d.create.addEventListener("click", () => dispatch({ kind: "create" }));
  d.faces.addEventListener("change", () => dispatch({ kind: "face", index: Number(d.faces.value) }));
  file.addEventListener("change", () => {
    const picked = file.files?.[0];
    if (picked) dispatch({ kind: "pickPhoto", file: picked });
  });

  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    const key = e.key.toLowerCase();
    const at = performance.now();
    if ((e.ctrlKey || e.metaKey) && key === "z") dispatch(e.shiftKey ? { kind: "redo", at } : { kind: "undo", at });
    else if ((e.ctrlKey || e.metaKey) && key === "y") dispatch({ kind: "redo", at });
    else if (e.ctrlKey || e.metaKey || e.altKey) return;
    else if (key === "d") dispatch({ kind: "tool", tool: Tool.DRAW });
    else if (key === "e") dispatch({ kind: "tool", tool: Tool.ERASE });
    else if (key === "a") dispatch({ kind: "tool", tool: "ear" });
    else if (key === "f") dispatch({ kind: "view", view: View.FRONT, at });
    else if (key === "s") dispatch({ kind: "view", view: View.SIDE, at });
    else return;
    e.preventDefault();
  });
}

// The page's state and the one pure function that changes it: every input
// (a pen sample, a button, a daemon's answer) is an Action; `reduce` returns
// the next state and the effects for the I/O loop (link.ts) to carry out.

import { create, type MessageInitShape } from "@bufbuild/protobuf";
import {
  ClientEventSchema,
  PreviewKind,
  RefusalCode,
  type ClientEvent,
  type Face,
  type ServerEvent,
  Tool,
  View,
  type FaceMesh,
  type ViewCurves,
  type WarpField,
} from "./gen/caricshop/v1/caricshop_pb";
import { type Camera, fitFace, fitPhoto, panBy, type Point, type Rect, recentre, type Size, toCanvas, visibleRect, zoomAt } from "./camera";

export type { Point, Size } from "./camera";

/** One pen sample in the current view's pixels (photo pixels). */
export interface Sample {
  x: number;
  y: number;
  pressure: number;
  tMs: number;
}

/** The photo the page draws on, decoded by the browser. */
export interface Photo {
  bytes: Uint8Array;
  image: ImageBitmap;
  size: Size;
}

/** A session this tab drew in, to resume after a reload. */
export interface Saved {
  sessionId: string;
  token: string;
}

/** An ear edit (§6.2): the ear's outline traced on the photo, and as
 * redrawn, photo pixels. */
export interface Ear {
  traced: Point[];
  redrawn: Point[];
}

/** The most points an ear outline is sent with (the stroke decimated). */
export const EAR_POINTS = 200;

/** What the pen does: the sketch engine's tools, or tracing an ear, which
 * stays on the page until both outlines are drawn. */
export type PenTool = Tool.DRAW | Tool.ERASE | "ear";

/** What a refusal puts back: the session as it was before the event. */
type Undone = Pick<State, "view" | "mouth" | "ear">;

/** An edit sent and not yet answered, for its round trip and its refusal. */
interface Pending {
  kind: "stroke" | "view" | "undo" | "redo" | "mouth" | "ear" | "auto";
  sentAt: number;
  before: Undone;
  /** A stroke's points (photo px, its view), shown where it was if refused. */
  points?: Point[];
}

/** The stroke being drawn: all its samples, and those not yet sent (an
 * ear stroke sends none). */
interface Stroke {
  tool: PenTool;
  points: Sample[];
  unsent: Sample[];
}

/** What the last answer on the drawing stream was. */
export type AnswerKind = "none" | "opened" | "updated" | "superseded" | "refused";

export interface Synthesis {
  running: boolean;
  stages: { stage: string; ms: number }[];
  received: number;
  total: number;
  /** The picture once it is whole: its PNG's Blob URL, decoded image and
   * size, and M_c as OBJ (a Blob URL) when it came. */
  picture: { url: string; image: ImageBitmap; size: Size; totalMs: number; meshUrl: string | null; xyz: number[] | null } | null;
  error: string | null;
}

export interface State {
  /** The canvas's size (CSS px) and the screen's pixel ratio. */
  box: Size;
  dpr: number;
  /** What part of the photo the canvas shows: the whole photo until a face
   * is open, then that face. */
  camera: Camera;
  /** What the camera was last fitted to, kept through a resize until the
   * user zooms or pans. */
  fitted: "photo" | "face" | null;
  /** A group photo is shown whole, every face's box drawn, until one is
   * chosen (tapped, drawn on, or from the menu); then it is zoomed to. */
  choosing: boolean;
  photo: Photo | null;
  faceIndex: number;
  /** Asked for at Open: the canvas's size in device pixels, capped. */
  previewSize: Size;
  connection: "none" | "opening" | "open" | "closed";
  /** The stream's first event is a Resume of a saved session. */
  resuming: boolean;
  sessionId: string;
  token: string;
  faces: Face[];
  front: ViewCurves | null;
  side: ViewCurves | null;
  /** The longest photo side the page can draw the warp of itself (WebGL
   * 2's texture limit; 0 without WebGL 2): a photo within it gets the warp
   * field, others JPEG previews. */
  maxTexture: number;
  /** The newest preview decoded (JPEG previews), the event it answers and
   * the part of the photo it shows (null: all of it). */
  preview: { image: ImageBitmap; eventIndex: number; region: Rect | null } | null;
  /** JPEG previews: the part of the photo asked for from each event on (the
   * Open's, index 0, is the whole photo; then each SetPreview's), oldest
   * first, so that a preview is drawn where its own region lies. */
  previewRegions: { index: number; region: Rect | null; size: Size }[];
  /** The newest warp (warp-field previews), and the event it answers. */
  warp: { field: WarpField; eventIndex: number } | null;
  view: View;
  tool: PenTool;
  stroke: Stroke | null;
  /** The mouth fill asked for ("auto", a template's id, "" none):
   * refinements are session edits
   * that only Synthesize applies, and undo leaves them. */
  mouth: string;
  /** The ear edit asked for, drawn faintly over the photo until cleared. */
  ear: Ear | null;
  /** The ear's traced outline, kept until its redrawn one is drawn. */
  earTraced: Point[] | null;
  /** The stream index the next event gets (the Attach's Open is 0). */
  nextIndex: number;
  pending: ReadonlyMap<number, Pending>;
  lastAnswer: AnswerKind;
  counts: { updated: number; superseded: number; refused: number; previewDropped: number };
  roundTripMs: number | null;
  refusal: { eventIndex: number; code: string; message: string } | null;
  message: string;
  error: string | null;
  synthesis: Synthesis | null;
  /** The canvas shows the sketch (the photo, its warp, the curves) or the
   * synthesized picture beside the photo, split at `split` (a share of the
   * canvas's width: photo left of it, picture right). */
  showing: "sketch" | "result" | "turn";
  split: number;
  /** The face mesh (once a session) and M_c now, where the page draws the
   * 3D face (the side view's face, the 3D view). */
  faceMesh: FaceMesh | null;
  meshXyz: number[] | null;
  /** The synthesis will fill M_c's mouth (the daemon says so with every
   * answer): the page's own preview shows the opening dark, as the warp
   * alone shows the photo's closed lips stretched. */
  mouthFilled: boolean;
  /** The 3D view's turn (radians): about the face's vertical axis, then its
   * horizontal one; and where a drag that turns it last was (canvas CSS px). */
  orbit: { yaw: number; pitch: number };
  orbitFrom: Point | null;
  /** The original photo shown while held ("before"), no warp nor curves. */
  before: boolean;
  /** The last refused stroke, shown where it was until the next one. */
  refusedStroke: { view: View; points: Point[] } | null;
}

export type Action =
  | { kind: "resize"; box: Size; dpr: number }
  | { kind: "pickPhoto"; file: File | null }
  /** `saved`: the session this tab last drew on this photo in, if any. */
  | { kind: "photo"; photo: Photo; saved: Saved | null }
  | { kind: "photoFailed"; error: string }
  | { kind: "face"; index: number }
  | { kind: "server"; event: ServerEvent; at: number }
  | { kind: "streamEnded"; error: string | null }
  | { kind: "sendFailed"; error: string }
  | { kind: "preview"; image: ImageBitmap; eventIndex: number }
  /** The camera has stayed still since the last `settlePreview`. */
  | { kind: "previewSettled" }
  /** `eraser`: the pen's eraser end, which erases whatever the tool. */
  | { kind: "penDown"; sample: Sample; eraser?: boolean }
  /** A touch that did not move: on another face's box, it opens that face. */
  | { kind: "tap"; at: Point }
  /** Zoom by `factor` about `at`, pan by (dx, dy): canvas CSS px. */
  | { kind: "zoom"; factor: number; at: Point }
  | { kind: "pan"; dx: number; dy: number }
  | { kind: "fit"; to: "face" | "photo" }
  | { kind: "penMove"; samples: Sample[] }
  | { kind: "penUp"; samples: Sample[]; at: number }
  | { kind: "frame" }
  | { kind: "tool"; tool: PenTool }
  | { kind: "mouth"; id: string; at: number }
  | { kind: "clearEar"; at: number }
  | { kind: "view"; view: View; at: number }
  | { kind: "undo"; at: number }
  /** "auto" at `strength` (0–2): one sketch edit the daemon draws. */
  | { kind: "auto"; strength: number; at: number }
  | { kind: "redo"; at: number }
  | { kind: "create" }
  | { kind: "synthStage"; stage: string; ms: number }
  | { kind: "synthBytes"; received: number; total: number }
  | { kind: "synthDone"; url: string; image: ImageBitmap; size: Size; totalMs: number; meshUrl: string | null }
  | { kind: "show"; what: "sketch" | "result" | "turn" }
  /** Where the result's split is: canvas CSS px from its left. */
  | { kind: "split"; x: number }
  | { kind: "before"; on: boolean }
  | { kind: "downloadJpeg" }
  | { kind: "downloadGlb" }
  | { kind: "synthFailed"; error: string };

/** An event numbered for the stream (SendRequest.first_event_index). */
export interface Numbered {
  index: number;
  event: ClientEvent;
}

export type Effect =
  /** Load the daemon's default photo (null) or a picked file. */
  | { kind: "loadPhoto"; file: File | null }
  /** Let the current stream go (once what it was sent is delivered) and
   * open one with this Attach. */
  | { kind: "attach"; event: ClientEvent }
  /** Keep the session for a reload of this tab to resume; or forget it. */
  | { kind: "save"; saved: Saved | null }
  | { kind: "send"; events: Numbered[] }
  | { kind: "decodePreview"; jpeg: Uint8Array; eventIndex: number }
  /** Reduce `previewSettled` once the camera has been still a moment (each
   * new one restarts the wait): JPEG previews follow the zoom without an
   * encode per wheel step. */
  | { kind: "settlePreview" }
  /** Run one animation frame, then reduce `frame` (batches pen moves). */
  | { kind: "frame" }
  | { kind: "synthesize"; sessionId: string; token: string }
  /** The picture at full resolution as a JPEG file, named `name`. */
  | { kind: "saveJpeg"; image: ImageBitmap; name: string }
  /** The 3D caricature as glTF (GLB), textured with the picture at `url`. */
  | { kind: "saveGlb"; mesh: FaceMesh; xyz: number[]; url: string; size: Size; name: string };

/** The strongest auto (the session format's MAX_AUTO_STRENGTH). */
export const MAX_AUTO_STRENGTH = 2;

/** The 3D view's turn when it opens: the face three quarters on. */
export const ORBIT_YAW = 0.6;
/** Radians the 3D view turns per CSS px dragged. */
export const ORBIT_RATE = 0.01;

/** The longest side a preview is asked for at, px. */
export const PREVIEW_CAP = 2048;
/** The most pixels a preview is asked for with: enough for the face zoomed
 * to fill the canvas, and one JPEG encode per edit the daemon can afford. */
export const PREVIEW_PIXELS = 1_000_000;

export function initial(box: Size, dpr: number, maxTexture = 0): State {
  return {
    box,
    dpr,
    maxTexture,
    camera: { scale: 1, x: 0, y: 0 },
    fitted: null,
    choosing: false,
    photo: null,
    faceIndex: 0,
    previewSize: { width: 0, height: 0 },
    connection: "none",
    resuming: false,
    sessionId: "",
    token: "",
    faces: [],
    front: null,
    side: null,
    preview: null,
    previewRegions: [],
    warp: null,
    view: View.FRONT,
    tool: Tool.DRAW,
    stroke: null,
    mouth: "auto",
    ear: null,
    earTraced: null,
    nextIndex: 0,
    pending: new Map(),
    lastAnswer: "none",
    counts: { updated: 0, superseded: 0, refused: 0, previewDropped: 0 },
    roundTripMs: null,
    refusal: null,
    message: "loading the photo…",
    error: null,
    synthesis: null,
    showing: "sketch",
    split: 0.5,
    faceMesh: null,
    meshXyz: null,
    mouthFilled: false,
    orbit: { yaw: ORBIT_YAW, pitch: 0 },
    orbitFrom: null,
    before: false,
    refusedStroke: null,
  };
}

/** Whether the page draws the preview itself (the warp field) for the
 * state's photo. */
export function drawsWarp(state: State): boolean {
  const p = state.photo?.size;
  return p !== undefined && Math.max(p.width, p.height) <= state.maxTexture;
}

/** The preview size to ask for: the photo, no larger than PREVIEW_PIXELS
 * nor PREVIEW_CAP on its longer side, aspect kept. It is asked for at Open,
 * before the face (and so the zoom) is known; the page scales it. */
export function previewSize(photo: Size): Size {
  const k = Math.min(1, PREVIEW_CAP / Math.max(photo.width, photo.height), Math.sqrt(PREVIEW_PIXELS / (photo.width * photo.height)));
  return { width: Math.max(1, Math.round(photo.width * k)), height: Math.max(1, Math.round(photo.height * k)) };
}

const none: Effect[] = [];

export function reduce(state: State, action: Action): [State, Effect[]] {
  const [next, effects] = step(state, action);
  // JPEG previews of what the canvas shows, once the camera stops.
  if (next.camera !== state.camera && next.connection === "open" && !drawsWarp(next)) return [next, [...effects, { kind: "settlePreview" }]];
  return [next, effects];
}

function step(state: State, action: Action): [State, Effect[]] {
  switch (action.kind) {
    case "resize": {
      const resized = { ...state, box: action.box, dpr: action.dpr };
      if (state.fitted) return [framed(resized, state.fitted), none];
      const camera = state.photo ? recentre(state.camera, state.box, action.box, state.photo.size) : state.camera;
      return [{ ...resized, camera }, none];
    }
    case "pickPhoto":
      return [{ ...state, message: "loading the photo…", error: null }, [{ kind: "loadPhoto", file: action.file }]];
    case "photo":
      return open(framed({ ...state, photo: action.photo }, "photo"), 0, action.saved, true);
    case "photoFailed":
      return [{ ...state, error: action.error }, none];
    case "face":
      return state.photo && action.index !== state.faceIndex && action.index < state.faces.length ? open(state, action.index) : [state, none];

    case "server":
      return answer(state, action.event, action.at);
    case "streamEnded":
      return [
        { ...state, connection: "closed", stroke: null, error: action.error ?? state.error, message: "the session ended: pick a photo to start another" },
        none,
      ];
    case "sendFailed":
      return [{ ...state, error: `sending events failed: ${action.error}` }, none];
    case "previewSettled":
      return askPreview(state);
    case "preview":
      // Decodes may finish out of order: keep the newest event's frame.
      if (state.preview && state.preview.eventIndex > action.eventIndex) return [state, none];
      return [{ ...state, preview: { image: action.image, eventIndex: action.eventIndex, region: regionOf(state, action.eventIndex) } }, none];
    case "penDown": {
      if (state.showing === "result") return [{ ...state, split: splitAt(state, action.sample) }, none];
      if (state.showing === "turn") return [{ ...state, orbitFrom: toCanvas(state.camera, action.sample) }, none];
      if (state.connection !== "open" || state.stroke) return [state, none];
      // In a group photo, the pen put down on another face chooses it: no
      // curve of this face is there to draw on.
      const other = state.view === View.FRONT ? faceAt(state, action.sample) : null;
      if (other !== null) return open(state, other);
      if (state.choosing && inBox(state.faces[state.faceIndex], action.sample)) return chosen(state);
      const tool = action.eraser ? Tool.ERASE : state.tool;
      if (tool === "ear") {
        // The ear is traced on the photo, which only the front view shows.
        if (state.view !== View.FRONT) return [state, none];
        return [{ ...state, stroke: { tool, points: [action.sample], unsent: [] } }, none];
      }
      const stroke = { tool, points: [action.sample], unsent: [] };
      return emit({ ...state, stroke }, { case: "strokeBegin", value: { tool, view: state.view, sample: action.sample } });
    }
    case "penMove": {
      if (state.showing === "result" && action.samples.length > 0) return [{ ...state, split: splitAt(state, action.samples[action.samples.length - 1]) }, none];
      if (state.showing === "turn") return [turned(state, action.samples), none];
      const stroke = state.stroke;
      if (!stroke || action.samples.length === 0) return [state, none];
      if (stroke.tool === "ear") return [{ ...state, stroke: { ...stroke, points: [...stroke.points, ...action.samples] } }, none];
      const next = { ...state, stroke: { ...stroke, points: [...stroke.points, ...action.samples], unsent: [...stroke.unsent, ...action.samples] } };
      // The first unsent sample asks for a frame; the others ride along.
      return [next, stroke.unsent.length === 0 ? [{ kind: "frame" }] : none];
    }
    case "frame": {
      const stroke = state.stroke;
      if (!stroke || stroke.unsent.length === 0) return [state, none];
      return emit({ ...state, stroke: { ...stroke, unsent: [] } }, { case: "strokeMove", value: { samples: stroke.unsent } });
    }
    case "penUp": {
      if (state.orbitFrom) return [{ ...state, orbitFrom: null }, none];
      const stroke = state.stroke;
      if (!stroke) return [state, none];
      if (stroke.tool === "ear") return earStroke({ ...state, stroke: null }, [...stroke.points, ...action.samples], action.at);
      const points = [...stroke.points, ...action.samples].map(({ x, y }) => ({ x, y }));
      const pending = withPending(state, "stroke", action.at, points);
      return emit({ ...state, stroke: null, pending, refusedStroke: null }, { case: "strokeEnd", value: { samples: [...stroke.unsent, ...action.samples] } });
    }
    case "tap": {
      if (state.connection !== "open" || state.view !== View.FRONT) return [state, none];
      const other = faceAt(state, action.at);
      if (other !== null) return open(state, other);
      return state.choosing && inBox(state.faces[state.faceIndex], action.at) ? chosen(state) : [state, none];
    }
    case "zoom":
    case "pan":
    case "fit":
      return navigate(state, action);
    case "tool":
      return [{ ...state, tool: action.tool }, none];
    case "mouth":
      if (state.connection !== "open" || state.stroke || action.id === state.mouth) return [state, none];
      return emit({ ...state, mouth: action.id, pending: withPending(state, "mouth", action.at) }, { case: "mouthTemplate", value: { id: action.id } });
    case "clearEar":
      if (state.connection !== "open" || state.stroke) return [state, none];
      // A traced outline alone never left the page.
      if (!state.ear) return [{ ...state, earTraced: null }, none];
      return emit({ ...state, ear: null, earTraced: null, pending: withPending(state, "ear", action.at) }, { case: "earEdit", value: {} });
    case "view":
      if (state.showing !== "sketch" && !state.stroke) state = { ...state, showing: "sketch" };
      if (state.connection !== "open" || state.stroke || action.view === state.view) return [state, none];
      return emit({ ...state, view: action.view, pending: withPending(state, "view", action.at) }, { case: "setView", value: { view: action.view } });
    case "auto":
      if (state.connection !== "open" || state.stroke || !(action.strength >= 0 && action.strength <= MAX_AUTO_STRENGTH)) return [state, none];
      return emit({ ...state, showing: "sketch", pending: withPending(state, "auto", action.at) }, { case: "auto", value: { strength: action.strength } });
    case "undo":
    case "redo":
      if (state.connection !== "open" || state.stroke) return [state, none];
      return emit({ ...state, pending: withPending(state, action.kind, action.at) }, { case: action.kind, value: {} });
    case "create": {
      if (state.connection !== "open" || state.synthesis?.running) return [state, none];
      const synthesis: Synthesis = { running: true, stages: [], received: 0, total: 0, picture: null, error: null };
      return [{ ...state, synthesis }, [{ kind: "synthesize", sessionId: state.sessionId, token: state.token }]];
    }
    case "synthStage":
      return synthesis(state, (s) => ({ ...s, stages: [...s.stages, { stage: action.stage, ms: action.ms }] }));
    case "synthBytes":
      return synthesis(state, (s) => ({ ...s, received: action.received, total: action.total }));
    case "synthDone": {
      // M_c as the picture shows it, for its glTF.
      const picture = { url: action.url, image: action.image, size: action.size, totalMs: action.totalMs, meshUrl: action.meshUrl, xyz: state.meshXyz };
      // The result opens large, beside the photo.
      const [next, effects] = synthesis(state, (s) => ({ ...s, running: false, picture }));
      return [next.synthesis ? { ...next, showing: "result", split: 0.5, stroke: null } : next, effects];
    }
    case "show":
      if (action.what === "result" && !state.synthesis?.picture) return [state, none];
      if (action.what === "turn" && !(state.faceMesh && state.meshXyz)) return [state, none];
      if (state.stroke) return [state, none];
      return [{ ...state, showing: action.what, orbit: action.what === "turn" && state.showing !== "turn" ? { yaw: ORBIT_YAW, pitch: 0 } : state.orbit }, none];
    case "split":
      return state.showing === "result" ? [{ ...state, split: clamp(action.x / Math.max(1, state.box.width), 1) }, none] : [state, none];
    case "before":
      return [{ ...state, before: action.on && state.showing === "sketch" }, none];
    case "downloadGlb": {
      const picture = state.synthesis?.picture;
      if (!picture?.xyz || !state.faceMesh) return [state, none];
      return [state, [{ kind: "saveGlb", mesh: state.faceMesh, xyz: picture.xyz, url: picture.url, size: picture.size, name: "caricature.glb" }]];
    }
    case "downloadJpeg": {
      const picture = state.synthesis?.picture;
      return picture ? [state, [{ kind: "saveJpeg", image: picture.image, name: "caricature.jpg" }]] : [state, none];
    }
    case "synthFailed":
      return synthesis(state, (s) => ({ ...s, running: false, error: action.error }));
  }
}

/** JPEG previews from now on of what the canvas shows (SetPreview), at the
 * canvas's device pixels, within PREVIEW_PIXELS and no finer than the photo;
 * nothing if that is what was asked for last. */
function askPreview(state: State): [State, Effect[]] {
  const photo = state.photo;
  if (!photo || state.connection !== "open" || drawsWarp(state)) return [state, none];
  const rect = visibleRect(state.camera, state.box, photo.size);
  if (!rect) return [state, none];
  const k = Math.min(1, state.camera.scale * state.dpr, PREVIEW_CAP / Math.max(rect.width, rect.height), Math.sqrt(PREVIEW_PIXELS / (rect.width * rect.height)));
  const size = { width: Math.max(1, Math.round(rect.width * k)), height: Math.max(1, Math.round(rect.height * k)) };
  const last = state.previewRegions[state.previewRegions.length - 1];
  const same = (a: Rect | null) => a !== null && a.x === rect.x && a.y === rect.y && a.width === rect.width && a.height === rect.height;
  if (last && same(last.region) && last.size.width === size.width && last.size.height === size.height) return [state, none];
  const region = { x0: rect.x, y0: rect.y, x1: rect.x + rect.width, y1: rect.y + rect.height };
  const index = state.nextIndex;
  const [next, effects] = emit(state, { case: "setPreview", value: { size, region } });
  // Previews older than the one shown are not drawn: the entries before
  // the one in force for it can go.
  const shown = state.preview?.eventIndex ?? 0;
  let from = 0;
  state.previewRegions.forEach((r, k) => {
    if (r.index <= shown) from = k;
  });
  return [{ ...next, previewRegions: [...state.previewRegions.slice(from), { index, region: rect, size }] }, effects];
}

/** The part of the photo the preview answering event `index` shows: the
 * last one asked for before it (null: the whole photo). */
function regionOf(state: State, index: number): Rect | null {
  let region: Rect | null = null;
  for (const r of state.previewRegions) if (r.index <= index) region = r.region;
  return region;
}

/** The camera moved by a gesture or a fit button; not while a stroke is
 * drawn (a palm on the screen must not move the photo under the pen). */
function navigate(state: State, action: Extract<Action, { kind: "zoom" | "pan" | "fit" }>): [State, Effect[]] {
  const photo = state.photo;
  if (!photo || state.stroke) return [state, none];
  if (action.kind === "fit") return action.to === "face" ? chosen(state) : [framed(state, "photo"), none];
  const camera =
    action.kind === "zoom" ? zoomAt(state.camera, action.factor, action.at, photo.size, state.box) : panBy(state.camera, action.dx, action.dy, photo.size, state.box);
  return [{ ...state, camera, fitted: null }, none];
}

/** The camera fitted to the whole photo or to the open face (where there is
 * one with a box), and remembered as fitted. */
function framed(state: State, to: "photo" | "face"): State {
  const face = state.faces[state.faceIndex];
  if (to === "face" && face && face.width > 0 && face.height > 0) return { ...state, camera: fitFace(face, state.box), fitted: "face" };
  if (!state.photo) return state;
  return { ...state, camera: fitPhoto(state.photo.size, state.box), fitted: "photo" };
}

/** The face whose box holds `p` (photo pixels), if it is not the face being
 * drawn on and `p` is not in that face's box too. */
export function faceAt(state: State, p: Point): number | null {
  const current = state.faces[state.faceIndex];
  if (!current || inBox(current, p)) return null;
  const k = state.faces.findIndex((f) => inBox(f, p));
  return k >= 0 ? k : null;
}

function inBox(f: Face | undefined, p: Point): boolean {
  return f !== undefined && p.x >= f.x && p.x < f.x + f.width && p.y >= f.y && p.y < f.y + f.height;
}

/** The open face chosen in a group photo: zoomed to. */
function chosen(state: State): [State, Effect[]] {
  return [framed({ ...state, choosing: false }, "face"), none];
}

/** A new session on face `faceIndex` of the photo, or `saved` taken up
 * (a reload); the current one, if any, is ended. A face asked for by number
 * (not the first open of a photo) is chosen: it is zoomed to once open. */
function open(state: State, faceIndex: number, saved: Saved | null = null, first = false): [State, Effect[]] {
  const photo = state.photo;
  if (!photo) return [state, none];
  const size = previewSize(photo.size);
  const previewKind = drawsWarp(state) ? PreviewKind.WARP_FIELD : PreviewKind.JPEG;
  const event = saved
    ? create(ClientEventSchema, { event: { case: "resume", value: { sessionId: saved.sessionId, token: saved.token, previewSize: size, previewKind, mesh: drawsWarp(state) } } })
    : create(ClientEventSchema, {
        event: { case: "open", value: { photo: { case: "photoBytes", value: photo.bytes }, faceIndex, previewSize: size, previewKind, mesh: drawsWarp(state) } },
      });
  const next: State = {
    ...initial(state.box, state.dpr, state.maxTexture),
    camera: state.camera,
    fitted: state.fitted,
    choosing: first && saved === null,
    photo,
    faceIndex,
    faces: state.faces,
    previewSize: size,
    previewRegions: [{ index: 0, region: null, size }],
    tool: state.tool,
    connection: "opening",
    resuming: saved !== null,
    nextIndex: 1,
    message: saved ? "taking up the session…" : "finding the face…",
  };
  // The session being left is ended on purpose: End, after what it was sent.
  const [, ending] = state.connection === "open" || state.connection === "opening" ? emit(state, { case: "end", value: {} }) : [state, none];
  return [next, [...ending, { kind: "attach", event }]];
}

/** Appends one event to the stream: numbered, and handed to the link. */
function emit(state: State, event: MessageInitShape<typeof ClientEventSchema>["event"]): [State, Effect[]] {
  const numbered = { index: state.nextIndex, event: create(ClientEventSchema, { event }) };
  return [{ ...state, nextIndex: state.nextIndex + 1 }, [{ kind: "send", events: [numbered] }]];
}

function withPending(state: State, kind: Pending["kind"], at: number, points?: Point[]): ReadonlyMap<number, Pending> {
  const before = { view: state.view, mouth: state.mouth, ear: state.ear };
  return new Map(state.pending).set(state.nextIndex, { kind, sentAt: at, before, points });
}

/** The 3D view turned by a drag to the last of `samples` (photo px). */
function turned(state: State, samples: Sample[]): State {
  const from = state.orbitFrom;
  const last = samples[samples.length - 1];
  if (!from || !last) return state;
  const to = toCanvas(state.camera, last);
  const pitch = clamp(state.orbit.pitch + (to.y - from.y) * ORBIT_RATE + Math.PI / 2, Math.PI) - Math.PI / 2;
  return { ...state, orbit: { yaw: state.orbit.yaw + (to.x - from.x) * ORBIT_RATE, pitch }, orbitFrom: to };
}

/** The split (a share of the canvas's width) at a photo point. */
function splitAt(state: State, p: Point): number {
  return clamp(((p.x - state.camera.x) * state.camera.scale) / Math.max(1, state.box.width), 1);
}

/** An ear stroke ended: the first one traces the ear's outline, the
 * second redraws it and sends both. */
function earStroke(state: State, samples: Sample[], at: number): [State, Effect[]] {
  const photo = state.photo;
  if (!photo) return [state, none];
  // The pen may leave the canvas while captured; the daemon wants points inside the photo.
  const inside = samples.map((p) => ({ x: clamp(p.x, photo.size.width), y: clamp(p.y, photo.size.height) }));
  const outline = decimate(inside, EAR_POINTS);
  if (outline.length < 2) return [state, none];
  if (!state.earTraced) return [{ ...state, earTraced: outline }, none];
  const ear = { traced: state.earTraced, redrawn: outline };
  return emit({ ...state, ear, earTraced: null, pending: withPending(state, "ear", at) }, { case: "earEdit", value: ear });
}

function clamp(v: number, max: number): number {
  return Math.min(Math.max(v, 0), max);
}

/** `points` without repeats of the point before, then at most `max` of
 * them evenly spaced by index, the first and the last kept. */
export function decimate(points: Point[], max: number): Point[] {
  const distinct = points.filter((p, k) => k === 0 || p.x !== points[k - 1].x || p.y !== points[k - 1].y);
  if (distinct.length <= max) return distinct;
  return Array.from({ length: max }, (_, k) => distinct[Math.round((k * (distinct.length - 1)) / (max - 1))]);
}

function synthesis(state: State, change: (s: Synthesis) => Synthesis): [State, Effect[]] {
  return state.synthesis ? [{ ...state, synthesis: change(state.synthesis) }, none] : [state, none];
}

function answer(state: State, event: ServerEvent, at: number): [State, Effect[]] {
  switch (event.event.case) {
    case "opened": {
      const o = event.event.value;
      const faceIndex = o.faceIndex;
      const taken = state.resuming ? ` (taken up: ${o.edits} edits)` : "";
      const message =
        state.choosing && o.faces.length > 1
          ? `${o.faces.length} faces: tap one, or put the pen on it, to draw on it (face 1 is open)`
          : `session ${o.sessionId.slice(0, 8)}…${taken} on face ${faceIndex + 1} of ${o.faces.length}: draw on the curves`;
      // A group photo's first open waits, whole, for a face to be chosen;
      // otherwise the face fills the canvas.
      const choosing = state.choosing && o.faces.length > 1;
      const next: State = {
        ...state,
        choosing,
        faceIndex,
        resuming: false,
        connection: "open",
        sessionId: o.sessionId,
        token: o.token,
        faces: o.faces,
        front: o.front ?? null,
        side: o.side ?? null,
        // A resumed session's own view, mouth and ear (a new one's are the
        // defaults).
        view: o.view === View.SIDE ? View.SIDE : View.FRONT,
        mouth: o.mouthTemplate,
        ear: o.ear && o.ear.traced.length > 0 ? { traced: o.ear.traced.map(({ x, y }) => ({ x, y })), redrawn: o.ear.redrawn.map(({ x, y }) => ({ x, y })) } : null,
        earTraced: null,
        lastAnswer: "opened",
        message,
        error: null,
        warp: o.warp ? { field: o.warp, eventIndex: 0 } : state.warp,
        faceMesh: o.mesh ?? null,
        meshXyz: o.meshXyz.length > 0 ? o.meshXyz : null,
        mouthFilled: o.mouthFilled,
      };
      const save: Effect = { kind: "save", saved: { sessionId: o.sessionId, token: o.token } };
      // A resumed session already has edits: its preview shows them.
      return [choosing ? next : framed(next, "face"), o.previewJpeg.length > 0 ? [save, { kind: "decodePreview", jpeg: o.previewJpeg, eventIndex: 0 }] : [save]];
    }
    case "updated": {
      const u = event.event.value;
      const index = Number(u.eventIndex);
      const [pending, roundTripMs] = settle(state, index, at);
      const counts = { ...state.counts };
      if (u.superseded) {
        // Its curves are empty: the newer edit's answer carries them.
        counts.superseded += 1;
        return [{ ...state, pending, roundTripMs, counts, lastAnswer: "superseded", refusal: null, error: null }, none];
      }
      counts.updated += 1;
      if (u.previewDropped) counts.previewDropped += 1;
      const next: State = {
        ...state,
        pending,
        roundTripMs,
        counts,
        front: u.front ?? state.front,
        side: u.side ?? state.side,
        lastAnswer: "updated",
        refusal: null,
        error: null,
        message: timings(u.timings),
        warp: u.warp ? { field: u.warp, eventIndex: index } : state.warp,
        meshXyz: u.meshXyz.length > 0 ? u.meshXyz : state.meshXyz,
        mouthFilled: u.mouthFilled,
      };
      const effects: Effect[] = u.previewJpeg.length > 0 ? [{ kind: "decodePreview", jpeg: u.previewJpeg, eventIndex: index }] : none;
      return [next, effects];
    }
    case "refused": {
      const r = event.event.value;
      const index = Number(r.eventIndex);
      const was = state.pending.get(index);
      const [pending, roundTripMs] = settle(state, index, at);
      const code = RefusalCode[r.code] ?? String(r.code);
      const counts = { ...state.counts, refused: state.counts.refused + 1 };
      const refusal = { eventIndex: index, code, message: r.message };
      // The saved session is gone (ended, or the daemon forgot it): a new one.
      if (index === 0 && state.resuming) {
        const [next, effects] = open({ ...state, resuming: false }, state.faceIndex);
        return [next, [{ kind: "save", saved: null }, ...effects]];
      }
      // The Open itself refused: there is no session to draw on.
      const connection = index === 0 ? "closed" : state.connection;
      const refusedStroke = was?.points ? { view: was.before.view, points: was.points } : state.refusedStroke;
      const next: State = { ...state, ...undone(was), pending, roundTripMs, counts, connection, refusal, refusedStroke, lastAnswer: "refused", error: `refused event ${index} (${code}): ${r.message}` };
      return [next, none];
    }
    case undefined:
      return [state, none];
  }
}

/** What a refused view switch or refinement puts back: the session kept
 * what it had. */
function undone(was: Pending | undefined): Partial<Undone> {
  switch (was?.kind) {
    case "view":
      return { view: was.before.view };
    case "mouth":
      return { mouth: was.before.mouth };
    case "ear":
      return { ear: was.before.ear };
    default:
      return {};
  }
}

/** The pending map without `index`, and the round trip it took. */
function settle(state: State, index: number, at: number): [ReadonlyMap<number, Pending>, number | null] {
  const was = state.pending.get(index);
  if (!was) return [state.pending, state.roundTripMs];
  const pending = new Map(state.pending);
  pending.delete(index);
  return [pending, at - was.sentAt];
}

function timings(stages: { stage: string; ms: number }[]): string {
  return stages.map((t) => `${t.stage} ${t.ms.toFixed(1)}`).join(" · ");
}

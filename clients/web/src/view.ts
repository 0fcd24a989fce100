// The page as a function of the state: the canvas (photo or preview, the
// view's curves, the stroke being drawn), the controls, the status line,
// the synthesis panel, and the state as JSON for tests and the curious.

import type { PhotoLayer } from "./gl";
import { Tool, View, type ViewCurves, type WarpField } from "./gen/caricshop/v1/caricshop_pb";
import { drawsWarp, type Point, type State } from "./state";
import { type FaceDraw, faceDraw, orbitView, SIDE_VIEW } from "./face";
import { subdivision, type WarpMesh, warpMesh } from "./warp";

/** The page's elements render writes to (index.html). */
export interface Dom {
  canvas: HTMLCanvasElement;
  /** Under the canvas: the photo and its warp in WebGL, where the page
   * draws the preview itself (null: the canvas draws JPEG previews). */
  layer: PhotoLayer | null;
  draw: HTMLButtonElement;
  erase: HTMLButtonElement;
  ear: HTMLButtonElement;
  clearEar: HTMLButtonElement;
  mouth: HTMLSelectElement;
  front: HTMLButtonElement;
  side: HTMLButtonElement;
  fitFace: HTMLButtonElement;
  fitPhoto: HTMLButtonElement;
  before: HTMLButtonElement;
  showResult: HTMLButtonElement;
  turn: HTMLButtonElement;
  auto: HTMLButtonElement;
  autoStrength: HTMLInputElement;
  downloadJpeg: HTMLButtonElement;
  downloadMesh: HTMLAnchorElement;
  downloadGlb: HTMLButtonElement;
  undo: HTMLButtonElement;
  redo: HTMLButtonElement;
  faces: HTMLSelectElement;
  create: HTMLButtonElement;
  status: HTMLElement;
  progress: HTMLOListElement;
  picture: HTMLImageElement;
  download: HTMLAnchorElement;
  state: HTMLElement;
}

export function dom(layer: PhotoLayer | null): Dom {
  const get = <T extends HTMLElement>(id: string) => {
    const el = document.getElementById(id);
    if (!el) throw new Error(`index.html lacks #${id}`);
    return el as T;
  };
  return {
    canvas: get("canvas"),
    layer,
    draw: get("tool-draw"),
    erase: get("tool-erase"),
    ear: get("tool-ear"),
    clearEar: get("ear-clear"),
    mouth: get("mouth"),
    front: get("view-front"),
    side: get("view-side"),
    fitFace: get("fit-face"),
    fitPhoto: get("fit-photo"),
    before: get("before"),
    showResult: get("show-result"),
    turn: get("view-3d"),
    auto: get("auto"),
    autoStrength: get("auto-strength"),
    downloadJpeg: get("download-jpeg"),
    downloadMesh: get("download-mesh"),
    downloadGlb: get("download-glb"),
    undo: get("undo"),
    redo: get("redo"),
    faces: get("faces"),
    create: get("create"),
    status: get("status"),
    progress: get("progress"),
    picture: get("picture"),
    download: get("download"),
    state: get("state"),
  };
}

const SIDE_PAPER = "#f3efe6";
/** The canvas beyond the photo's edge. */
const OUTSIDE = "#111";
const CURVE = "#19e3ff";
/** The inside of a mouth the synthesis will fill, in the page's preview. */
const MOUTH_INSIDE = "rgba(52, 18, 20, 0.88)";
const INK = { [Tool.DRAW]: "rgba(60, 255, 120, 0.9)", [Tool.ERASE]: "rgba(255, 60, 60, 0.55)", ear: "rgba(255, 200, 60, 0.9)" } as Record<State["tool"], string>;
/** The ear's outlines over the photo, faint: traced, and as redrawn. */
const EAR_TRACED = "rgba(255, 200, 60, 0.45)";
const FACE_BOX = "rgba(255, 255, 255, 0.8)";
const EAR_REDRAWN = "rgba(255, 120, 220, 0.5)";
/** A stroke the daemon refused, where it was drawn. */
const REFUSED = "rgba(255, 70, 70, 0.95)";
const SPLIT = "rgba(255, 255, 255, 0.9)";

/** The menu's mouth fills (MouthTemplate.id; models/mouth/): "auto" (a
 * mouth the caricature opened, where the photo's is closed), the templates,
 * "" for none. */
const MOUTH_TEMPLATES = ["auto", "obama", "obama3", "astronaut", ""];

export function render(state: State, d: Dom): void {
  drawCanvas(state, d.canvas);
  drawLayer(state, d.layer);
  const open = state.connection === "open";
  const idle = open && !state.stroke;
  press(d.draw, state.tool === Tool.DRAW);
  press(d.erase, state.tool === Tool.ERASE);
  press(d.ear, state.tool === "ear");
  press(d.front, state.view === View.FRONT);
  press(d.side, state.view === View.SIDE);
  for (const b of [d.front, d.side, d.undo, d.redo, d.auto]) b.disabled = !idle;
  d.fitFace.disabled = !state.faces[state.faceIndex] || state.stroke !== null;
  d.fitPhoto.disabled = !state.photo || state.stroke !== null;
  d.before.disabled = !state.photo || state.showing === "result";
  press(d.before, state.before);
  d.showResult.disabled = !state.synthesis?.picture;
  press(d.showResult, state.showing === "result");
  d.turn.disabled = !facesDrawn(state) || state.stroke !== null;
  press(d.turn, state.showing === "turn");
  d.canvas.classList.toggle("busy", state.connection === "opening" || state.pending.size > 0 || (state.synthesis?.running ?? false));
  d.clearEar.disabled = !idle || (state.ear === null && state.earTraced === null);
  renderMouth(state, d.mouth, idle);
  d.create.disabled = !open || (state.synthesis?.running ?? false);
  renderFaces(state, d.faces);
  d.status.textContent = statusLine(state);
  d.status.classList.toggle("error", state.error !== null);
  renderSynthesis(state, d);
  setText(d.state, JSON.stringify(exposed(state)));
}

function drawCanvas(state: State, canvas: HTMLCanvasElement): void {
  const photo = state.photo;
  if (!photo) return;
  const w = Math.max(1, Math.round(state.box.width * state.dpr));
  const h = Math.max(1, Math.round(state.box.height * state.dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
    canvas.style.width = `${state.box.width}px`;
    canvas.style.height = `${state.box.height}px`;
  }
  const ctx = canvas.getContext("2d");
  if (!ctx) return;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = OUTSIDE;
  ctx.fillRect(0, 0, w, h);
  // From here on, photo pixels: device px = (photo px − camera origin) · scale · dpr.
  const cam = state.camera;
  const scale = cam.scale * state.dpr;
  ctx.setTransform(scale, 0, 0, scale, -cam.x * scale, -cam.y * scale);
  const picture = state.synthesis?.picture;
  if (state.showing === "result" && picture) {
    drawResult(ctx, state, picture.image, w, scale);
    return;
  }
  if (state.showing === "turn") {
    // The 3D face, drawn by the photo layer; nothing over it.
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, w, h);
    return;
  }
  if (state.before) {
    // The photo as it was, nothing over it.
    if (!drawsWarp(state)) ctx.drawImage(photo.image, 0, 0, photo.size.width, photo.size.height);
    else {
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, w, h);
    }
    return;
  }
  if ((state.view === View.FRONT || facesDrawn(state)) && drawsWarp(state)) {
    // The photo layer under the canvas shows the photo and its warp, or
    // (side view) the caricature in profile on paper.
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.setTransform(scale, 0, 0, scale, -cam.x * scale, -cam.y * scale);
  } else if (state.view === View.FRONT) {
    // The preview (of the photo, or of the part the canvas showed when it
    // was asked for) drawn over its part of the photo's frame.
    ctx.imageSmoothingQuality = "high";
    const preview = state.preview;
    const region = preview?.region;
    if (!preview || region) ctx.drawImage(photo.image, 0, 0, photo.size.width, photo.size.height);
    if (preview) {
      const r = region ?? { x: 0, y: 0, ...photo.size };
      ctx.drawImage(preview.image, r.x, r.y, r.width, r.height);
    }
  } else {
    // There is no side preview: the profile's curves on paper.
    ctx.fillStyle = SIDE_PAPER;
    ctx.fillRect(0, 0, photo.size.width, photo.size.height);
  }
  ctx.lineJoin = "round";
  ctx.lineCap = "round";
  if (state.view === View.FRONT && state.mouthFilled) {
    // The warp shows the photo's closed lips stretched where the sketch
    // opened the mouth; the synthesis fills it: show it open.
    const lips = state.front?.curves.find((c) => c.name === "lips_inner");
    if (lips && lips.xy.length >= 6) {
      tracePath(ctx, lips.xy, true);
      ctx.fillStyle = MOUTH_INSIDE;
      ctx.fill();
    }
  }
  const curves = state.view === View.FRONT ? state.front : state.side;
  ctx.strokeStyle = state.view === View.FRONT ? CURVE : "#1b5fd0";
  ctx.lineWidth = (1.5 * state.dpr) / scale;
  for (const c of curves?.curves ?? []) {
    tracePath(ctx, c.xy, c.closed);
    ctx.stroke();
  }
  if (state.view === View.FRONT) {
    drawFaceBoxes(ctx, state, scale);
    ctx.lineWidth = (2 * state.dpr) / scale;
    polyline(ctx, state.ear?.traced ?? [], EAR_TRACED);
    polyline(ctx, state.ear?.redrawn ?? [], EAR_REDRAWN);
    // A new ear being traced, before its redrawn outline replaces the edit.
    polyline(ctx, state.earTraced ?? [], EAR_TRACED);
  }
  // A refused stroke stays where it was, dashed, until the next one.
  const refused = state.refusedStroke;
  if (refused && refused.view === state.view && refused.points.length > 1) {
    ctx.save();
    ctx.strokeStyle = REFUSED;
    ctx.lineWidth = (3 * state.dpr) / scale;
    ctx.setLineDash([(6 * state.dpr) / scale, (4 * state.dpr) / scale]);
    polyline(ctx, refused.points, REFUSED);
    ctx.restore();
  }
  const stroke = state.stroke;
  if (stroke) {
    ctx.strokeStyle = INK[stroke.tool] ?? CURVE;
    for (let k = 1; k < stroke.points.length; k++) {
      const a = stroke.points[k - 1];
      const b = stroke.points[k];
      ctx.lineWidth = ((stroke.tool === Tool.ERASE ? 10 : 2) * state.dpr * (0.5 + b.pressure)) / scale;
      ctx.beginPath();
      ctx.moveTo(a.x, a.y);
      ctx.lineTo(b.x, b.y);
      ctx.stroke();
    }
  }
}

/** The synthesized picture right of the split, the photo left of it (both
 * in photo pixels, through the camera), and the split's line. */
function drawResult(ctx: CanvasRenderingContext2D, state: State, picture: ImageBitmap, w: number, scale: number): void {
  const photo = state.photo;
  if (!photo) return;
  const { width: pw, height: ph } = photo.size;
  const cam = state.camera;
  // The split in photo x: canvas device px w·split.
  const x = cam.x + (state.split * w) / scale;
  ctx.drawImage(picture, 0, 0, pw, ph);
  ctx.save();
  ctx.beginPath();
  ctx.rect(0, 0, Math.max(0, Math.min(pw, x)), ph);
  ctx.clip();
  ctx.drawImage(photo.image, 0, 0, pw, ph);
  ctx.restore();
  ctx.strokeStyle = SPLIT;
  ctx.lineWidth = (2 * state.dpr) / scale;
  ctx.beginPath();
  ctx.moveTo(x, cam.y);
  ctx.lineTo(x, cam.y + ctx.canvas.height / scale);
  ctx.stroke();
}

/** The triangles of the newest warp at the subdivision the zoom needs,
 * made again only when either changes. */
let meshMade: { field: WarpField; k: number; mesh: WarpMesh } | null = null;

/** M_c as the photo layer draws it, made again when the mesh or M_c
 * changes; and the 3D view's turn for the state's orbit. */
let faceMade: { xyz: number[]; draw: FaceDraw } | null = null;
let orbitMade: { orbit: State["orbit"]; view: Float32Array } | null = null;

/** The side view and the 3D view draw the face (the page has its mesh). */
function facesDrawn(state: State): boolean {
  return state.faceMesh !== null && state.meshXyz !== null && drawsWarp(state);
}

function drawLayer(state: State, layer: PhotoLayer | null): void {
  const photo = state.photo;
  if (!layer || !photo || !drawsWarp(state) || state.showing === "result") return;
  const turning = state.showing === "turn";
  if ((turning || state.view === View.SIDE) && state.faceMesh && state.meshXyz) {
    if (faceMade?.xyz !== state.meshXyz) faceMade = { xyz: state.meshXyz, draw: faceDraw(state.faceMesh, state.meshXyz) };
    if (orbitMade?.orbit !== state.orbit) orbitMade = { orbit: state.orbit, view: orbitView(state.orbit.yaw, state.orbit.pitch) };
    layer.drawFace(photo, faceMade.draw, turning ? orbitMade.view : SIDE_VIEW, state.camera, state.box, state.dpr);
    return;
  }
  if (state.view !== View.FRONT) return;
  const field = state.before ? undefined : state.warp?.field;
  let mesh: WarpMesh | null = null;
  if (field && field.columns > 1 && field.rows > 1 && field.displacement.length === 2 * field.columns * field.rows) {
    const k = subdivision(field, state.camera.scale * state.dpr);
    if (meshMade === null || meshMade.field !== field || meshMade.k !== k) meshMade = { field, k, mesh: warpMesh(field, k) };
    mesh = meshMade.mesh;
  }
  layer.draw(photo, mesh, state.camera, state.box, state.dpr);
}

/** In a group photo, every other face's box (and the open one's while a
 * face is being chosen), numbered as the menu numbers them: a tap or the pen
 * put down in one chooses it. */
function drawFaceBoxes(ctx: CanvasRenderingContext2D, state: State, scale: number): void {
  if (state.faces.length < 2) return;
  ctx.save();
  ctx.strokeStyle = FACE_BOX;
  ctx.fillStyle = FACE_BOX;
  ctx.lineWidth = (1.5 * state.dpr) / scale;
  ctx.setLineDash([(6 * state.dpr) / scale, (4 * state.dpr) / scale]);
  ctx.font = `${(14 * state.dpr) / scale}px sans-serif`;
  state.faces.forEach((f, k) => {
    if (k === state.faceIndex && !state.choosing) return;
    ctx.strokeRect(f.x, f.y, f.width, f.height);
    ctx.fillText(`face ${k + 1}`, f.x, f.y - (4 * state.dpr) / scale);
  });
  ctx.restore();
}

function polyline(ctx: CanvasRenderingContext2D, points: Point[], colour: string): void {
  if (points.length < 2) return;
  ctx.strokeStyle = colour;
  ctx.beginPath();
  ctx.moveTo(points[0].x, points[0].y);
  for (const p of points.slice(1)) ctx.lineTo(p.x, p.y);
  ctx.stroke();
}

function press(button: HTMLButtonElement, on: boolean): void {
  const v = String(on);
  if (button.getAttribute("aria-pressed") !== v) button.setAttribute("aria-pressed", v);
}

function setText(el: HTMLElement, text: string): void {
  if (el.textContent !== text) el.textContent = text;
}

function renderFaces(state: State, select: HTMLSelectElement): void {
  const labels = state.faces.map((f, k) => `face ${k + 1} (${Math.round(f.width)}×${Math.round(f.height)} px, ${Math.round(f.score * 100)} %)`);
  const have = Array.from(select.options, (o) => o.text);
  if (have.join("\n") !== labels.join("\n")) select.replaceChildren(...labels.map((text, k) => new Option(text, String(k))));
  select.value = String(state.faceIndex);
  select.hidden = state.faces.length < 2;
  select.disabled = state.connection === "opening";
}

function renderMouth(state: State, select: HTMLSelectElement, idle: boolean): void {
  if (select.options.length === 0) select.replaceChildren(...MOUTH_TEMPLATES.map((id) => new Option(id || "none", id)));
  select.value = state.mouth;
  select.disabled = !idle;
}

function statusLine(state: State): string {
  const parts: string[] = [];
  // The ear tool's next step, beside whatever the last answer said.
  if (state.tool === "ear") parts.push(state.earTraced ? "ear: draw its new outline" : "ear: trace its outline");
  if (state.roundTripMs !== null) parts.push(`round trip ${Math.round(state.roundTripMs)} ms`);
  if (state.error) parts.push(state.error);
  else parts.push(state.message);
  const c = state.counts;
  if (c.superseded + c.previewDropped > 0) parts.push(`superseded ${c.superseded}, previews dropped ${c.previewDropped}`);
  return parts.join(" — ");
}

function renderSynthesis(state: State, d: Dom): void {
  const s = state.synthesis;
  const lines = s ? s.stages.map((t) => `${t.stage} ${t.ms.toFixed(0)} ms`) : [];
  if (s?.running) lines.push(s.total > 0 ? `picture ${Math.round((100 * s.received) / s.total)} %` : "working…");
  if (s?.error) lines.push(`failed: ${s.error}`);
  if (s?.picture) lines.push(`done in ${s.picture.totalMs.toFixed(0)} ms`);
  const have = Array.from(d.progress.children, (li) => li.textContent ?? "");
  if (have.join("\n") !== lines.join("\n")) {
    d.progress.replaceChildren(
      ...lines.map((text) => {
        const li = document.createElement("li");
        li.textContent = text;
        return li;
      }),
    );
  }
  const url = s?.picture?.url ?? "";
  if (d.picture.getAttribute("src") !== url) {
    if (url) d.picture.src = url;
    else d.picture.removeAttribute("src");
    d.download.href = url;
  }
  d.picture.hidden = !url;
  d.download.hidden = !url;
  d.downloadJpeg.hidden = !url;
  const mesh = s?.picture?.meshUrl ?? "";
  if (d.downloadMesh.getAttribute("href") !== mesh) d.downloadMesh.href = mesh;
  d.downloadMesh.hidden = !mesh;
  d.downloadGlb.hidden = !(s?.picture?.xyz && state.faceMesh);
}

/** What a test (or a person in the inspector) reads: `<pre id="state">`. */
function exposed(state: State) {
  const curves = (v: ViewCurves | null) => Object.fromEntries((v?.curves ?? []).map((c) => [c.name, { closed: c.closed, xy: c.xy.map((x) => Math.round(x * 100) / 100) }]));
  return {
    connection: state.connection,
    sessionId: state.sessionId,
    photo: state.photo?.size ?? null,
    box: state.box,
    dpr: state.dpr,
    camera: state.camera,
    previewSize: state.previewSize,
    faces: state.faces.length,
    faceBoxes: state.faces.map(({ x, y, width, height }) => ({ x, y, width, height })),
    faceIndex: state.faceIndex,
    choosing: state.choosing,
    view: View[state.view],
    tool: state.tool === "ear" ? "EAR" : Tool[state.tool],
    drawing: state.stroke !== null,
    strokeTool: state.stroke ? (state.stroke.tool === "ear" ? "EAR" : Tool[state.stroke.tool]) : null,
    nextIndex: state.nextIndex,
    unanswered: state.pending.size,
    lastAnswer: state.lastAnswer,
    counts: state.counts,
    roundTripMs: state.roundTripMs,
    refusal: state.refusal,
    message: state.message,
    error: state.error,
    preview: (drawsWarp(state) ? state.warp?.eventIndex : state.preview?.eventIndex) ?? null,
    previewRegion: state.preview?.region ?? null,
    previewKind: drawsWarp(state) ? "warp" : "jpeg",
    mouth: state.mouth,
    mouthFilled: state.mouthFilled,
    showing: state.showing,
    orbit: state.orbit,
    faceMesh: state.faceMesh ? state.faceMesh.photoXyz.length / 3 : null,
    split: state.split,
    before: state.before,
    refusedStroke: state.refusedStroke?.points.length ?? null,
    ear: state.ear,
    earTraced: state.earTraced?.length ?? null,
    curves: { front: curves(state.front), side: curves(state.side) },
    synthesis: state.synthesis && {
      running: state.synthesis.running,
      stages: state.synthesis.stages.map((t) => t.stage),
      received: state.synthesis.received,
      total: state.synthesis.total,
      picture: state.synthesis.picture && { size: state.synthesis.picture.size, totalMs: state.synthesis.picture.totalMs, mesh: state.synthesis.picture.meshUrl !== null },
      error: state.synthesis.error,
    },
  };
}

/** Begins a path through the points `xy` (x then y, photo pixels). */
function tracePath(ctx: CanvasRenderingContext2D, xy: number[], closed: boolean) {
  ctx.beginPath();
  for (let k = 0; k + 1 < xy.length; k += 2) {
    if (k === 0) ctx.moveTo(xy[k], xy[k + 1]);
    else ctx.lineTo(xy[k], xy[k + 1]);
  }
  if (closed) ctx.closePath();
}

// What part of the photo the canvas shows, and how far zoomed: pure functions
// of the camera, the canvas's box and the photo, used by the reducer (zoom,
// pan, fit) and by the view and the input (photo ↔ canvas coordinates).

/** Width and height, in whatever unit the field names. */
export interface Size {
  width: number;
  height: number;
}

/** A point; which pixels is said where it is used. */
export interface Point {
  x: number;
  y: number;
}

/** A rectangle in photo pixels (a face's box, the photo itself). */
export interface Rect {
  x: number;
  y: number;
  width: number;
  height: number;
}

/** `scale` CSS px per photo px; (x, y) the photo point at the canvas's
 * top-left corner. The side view's curves are in the same frame. */
export interface Camera {
  scale: number;
  x: number;
  y: number;
}

/** How much of the canvas the chosen face's box fills when fitted to it:
 * most of it, with room for the ears, hair and chin the box leaves out. */
export const FACE_FILL = 0.7;
/** The deepest zoom, CSS px per photo px (a photo pixel 16 px wide). */
export const MAX_SCALE = 16;
/** The widest: the whole photo at a quarter of the canvas. */
const MIN_OF_FIT = 0.25;
/** At least this share of the canvas, each way, shows the photo while it
 * can: panning cannot lose it off the edge. */
const KEEP = 0.25;

/** The camera that shows `rect` centred, filling `fill` of the canvas in its
 * tighter direction. */
export function fitRect(rect: Rect, box: Size, fill = 1): Camera {
  const s = fill * Math.min(box.width / rect.width, box.height / rect.height);
  const scale = Number.isFinite(s) && s > 0 ? Math.min(s, MAX_SCALE) : 1;
  return {
    scale,
    x: rect.x + rect.width / 2 - box.width / (2 * scale),
    y: rect.y + rect.height / 2 - box.height / (2 * scale),
  };
}

/** The whole photo, centred. */
export function fitPhoto(photo: Size, box: Size): Camera {
  return fitRect({ x: 0, y: 0, ...photo }, box);
}

/** The face's box filling FACE_FILL of the canvas. */
export function fitFace(face: Rect, box: Size): Camera {
  return fitRect(face, box, FACE_FILL);
}

/** A point on the canvas (CSS px from its top-left) in photo pixels. */
export function toPhoto(camera: Camera, at: Point): Point {
  return { x: camera.x + at.x / camera.scale, y: camera.y + at.y / camera.scale };
}

/** A photo point on the canvas (CSS px from its top-left). */
export function toCanvas(camera: Camera, p: Point): Point {
  return { x: (p.x - camera.x) * camera.scale, y: (p.y - camera.y) * camera.scale };
}

/** Zoomed by `factor` about `at` (canvas CSS px): the photo point under it
 * stays under it. Within MAX_SCALE and a quarter of the photo's fit. */
export function zoomAt(camera: Camera, factor: number, at: Point, photo: Size, box: Size): Camera {
  if (!Number.isFinite(factor) || factor <= 0) return camera;
  const least = MIN_OF_FIT * fitPhoto(photo, box).scale;
  const scale = Math.min(Math.max(camera.scale * factor, Math.min(least, MAX_SCALE)), MAX_SCALE);
  const p = toPhoto(camera, at);
  return keepInView({ scale, x: p.x - at.x / scale, y: p.y - at.y / scale }, photo, box);
}

/** Moved by (dx, dy) canvas CSS px: the photo follows the hand. */
export function panBy(camera: Camera, dx: number, dy: number, photo: Size, box: Size): Camera {
  if (!Number.isFinite(dx) || !Number.isFinite(dy)) return camera;
  return keepInView({ ...camera, x: camera.x - dx / camera.scale, y: camera.y - dy / camera.scale }, photo, box);
}

/** The canvas resized: the photo point at its centre stays at its centre. */
export function recentre(camera: Camera, from: Size, to: Size, photo: Size): Camera {
  const c = toPhoto(camera, { x: from.width / 2, y: from.height / 2 });
  return keepInView({ ...camera, x: c.x - to.width / (2 * camera.scale), y: c.y - to.height / (2 * camera.scale) }, photo, to);
}

/** `camera` moved the least so that the photo covers at least KEEP of the
 * canvas each way (or all of the photo shows, where it is smaller). */
function keepInView(camera: Camera, photo: Size, box: Size): Camera {
  const axis = (origin: number, photoLength: number, boxLength: number) => {
    const seen = boxLength / camera.scale;
    const need = Math.min(KEEP * seen, photoLength);
    // The visible span [origin, origin + seen] must overlap [0, photoLength] by `need`.
    return Math.min(Math.max(origin, need - seen), photoLength - need);
  };
  return { scale: camera.scale, x: axis(camera.x, photo.width, box.width), y: axis(camera.y, photo.height, box.height) };
}

/** The part of the photo the canvas shows, in whole photo pixels (null when
 * none of it does). */
export function visibleRect(camera: Camera, box: Size, photo: Size): Rect | null {
  const a = toPhoto(camera, { x: 0, y: 0 });
  const b = toPhoto(camera, { x: box.width, y: box.height });
  const x0 = Math.max(0, Math.floor(a.x));
  const y0 = Math.max(0, Math.floor(a.y));
  const x1 = Math.min(photo.width, Math.ceil(b.x));
  const y1 = Math.min(photo.height, Math.ceil(b.y));
  return x1 > x0 && y1 > y0 ? { x: x0, y: y0, width: x1 - x0, height: y1 - y0 } : null;
}

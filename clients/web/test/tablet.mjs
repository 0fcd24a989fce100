// The tablet page against a running caricd, in headless Chromium driven by
// playwright-core: open, a refused stroke, erase and redraw the nose with
// real pointer events, side view and back, undo and redo, create; then the
// refinements (a mouth template, an ear traced and redrawn) and create again;
// a reload takes the session up again (its mouth template with it); last,
// the tab closed, the session ends after the daemon's detach grace.
//
//   CARICD_URL=http://127.0.0.1:PORT PHOTO=tests/fixtures/obama.jpg \
//     JOURNAL=its-journal-dir GRACE_S=its-detach-grace SHOTS=dir node test/tablet.mjs
// (test.sh starts the daemon and runs this.)

import assert from "node:assert/strict";
import { mkdir, readFile, stat, writeFile } from "node:fs/promises";
import { join } from "node:path";
import { chromium } from "playwright-core";

const url = process.env.CARICD_URL ?? assert.fail("CARICD_URL names the daemon");
const photoPath = process.env.PHOTO ?? assert.fail("PHOTO names the daemon's --photo");
const shots = process.env.SHOTS ?? "target/web-test";
const chromiumPath = process.env.CHROMIUM ?? "/usr/bin/chromium";
const groupPhoto = process.env.GROUP_PHOTO ?? assert.fail("GROUP_PHOTO names a photo of several faces");
const journal = process.env.JOURNAL ?? assert.fail("JOURNAL names the daemon's --journal");
const GRACE_S = Number(process.env.GRACE_S ?? assert.fail("GRACE_S is the daemon's --detach-grace-s"));
/** shapeRec on open and the synthesis take seconds on two cores. */
const SLOW = 180_000;

/** The photo's size from its JPEG frame header, independently of any decoder. */
function jpegSize(bytes) {
  for (let i = 2; i + 9 < bytes.length; ) {
    assert.equal(bytes[i], 0xff, "a JPEG marker");
    const marker = bytes[i + 1];
    const length = (bytes[i + 2] << 8) | bytes[i + 3];
    if (marker >= 0xc0 && marker <= 0xcf && ![0xc4, 0xc8, 0xcc].includes(marker)) {
      return { height: (bytes[i + 5] << 8) | bytes[i + 6], width: (bytes[i + 7] << 8) | bytes[i + 8] };
    }
    i += 2 + length;
  }
  throw new Error("no JPEG frame header");
}

const points = (curve) => Array.from({ length: curve.xy.length / 2 }, (_, k) => [curve.xy[2 * k], curve.xy[2 * k + 1]]);
const bbox = (pts) => {
  const xs = pts.map((p) => p[0]);
  const ys = pts.map((p) => p[1]);
  return { width: Math.max(...xs) - Math.min(...xs), height: Math.max(...ys) - Math.min(...ys), top: Math.min(...ys) };
};
const maxDistance = (a, b) => {
  assert.equal(a.length, b.length, "same point count");
  return Math.max(...a.map((p, k) => Math.hypot(p[0] - b[k][0], p[1] - b[k][1])));
};

/** A closed path through `pts` resampled every `step` px (as tests/scripts/make_scripts.py). */
function resample(pts, step) {
  const out = [pts[0]];
  let carry = 0;
  for (let k = 1; k < pts.length; k++) {
    const [ax, ay] = pts[k - 1];
    const [bx, by] = pts[k];
    const len = Math.hypot(bx - ax, by - ay);
    let d = step - carry;
    while (d <= len) {
      out.push([ax + ((bx - ax) * d) / len, ay + ((by - ay) * d) / len]);
      d += step;
    }
    carry = len - (d - step);
  }
  out.push(pts[pts.length - 1]);
  return out;
}

const browser = await chromium.launch({ executablePath: chromiumPath, args: ["--no-sandbox"] });
const failures = [];
try {
  await mkdir(shots, { recursive: true });
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 }, deviceScaleFactor: 1 });
  page.on("pageerror", (e) => failures.push(`page error: ${e.message}`));
  page.on("console", (m) => m.type() === "error" && failures.push(`console: ${m.text()}`));

  const state = async () => JSON.parse((await page.textContent("#state")) || "{}");
  /** Waits until the page's state satisfies `predicate` (a function source over `s`). */
  const until = async (predicate, what, timeout = 60_000) => {
    try {
      await page.waitForFunction((p) => new Function("s", `return ${p}`)(JSON.parse(document.getElementById("state").textContent || "{}")), predicate, { timeout, polling: 50 });
    } catch (e) {
      throw new Error(`waiting for ${what} (${predicate}): ${e.message}\nstate: ${JSON.stringify(await state()).slice(0, 600)}`);
    }
    return state();
  };
  const canvas = page.locator("#canvas");
  /** Photo pixels to page pixels, through the canvas's box and the page's
   * camera (what part of the photo the canvas shows); every point must be on
   * the canvas. */
  const toPage = async (s) => {
    const box = await canvas.boundingBox();
    const { scale, x: x0, y: y0 } = s.camera;
    return ([x, y]) => {
      const p = [box.x + (x - x0) * scale, box.y + (y - y0) * scale];
      assert.ok(p[0] >= box.x && p[0] < box.x + box.width && p[1] >= box.y && p[1] < box.y + box.height, `photo point ${[x, y]} is on the canvas`);
      return p;
    };
  };
  /** One stroke by real pointer events: down, a move per point, up. */
  const stroke = async (tool, pts) => {
    await page.click(`#tool-${tool}`);
    const at = await toPage(await state());
    const [x0, y0] = at(pts[0]);
    await page.mouse.move(x0, y0);
    await page.mouse.down();
    for (const p of pts.slice(1)) await page.mouse.move(...at(p));
    await page.mouse.up();
  };
  /** The canvas's colour at a photo pixel. */
  const pixel = (s, [x, y]) =>
    page.evaluate(
      ({ x, y, cam, dpr }) => {
        const c = document.getElementById("canvas");
        const at = (v, origin) => Math.floor((v - origin) * cam.scale * dpr);
        return Array.from(c.getContext("2d").getImageData(at(x, cam.x), at(y, cam.y), 1, 1).data);
      },
      { x, y, cam: s.camera, dpr: s.dpr },
    );
  const isCurveColour = ([r, g, b]) => r < 90 && g > 170 && b > 200;
  /** The mean RGB of the photo layer (WebGL) over a rect of photo pixels,
   * through the page's camera; and of the daemon's photo itself there. */
  const layerPixels = (s, r) =>
    page.evaluate(
      ({ r, cam, dpr }) => {
        const gl = document.getElementById("photo-layer");
        const c = new OffscreenCanvas(gl.width, gl.height);
        const ctx = c.getContext("2d");
        ctx.drawImage(gl, 0, 0);
        const at = (v, origin) => Math.round((v - origin) * cam.scale * dpr);
        const [x0, y0, x1, y1] = [at(r.x, cam.x), at(r.y, cam.y), at(r.x + r.width, cam.x), at(r.y + r.height, cam.y)];
        return Array.from(ctx.getImageData(x0, y0, x1 - x0, y1 - y0).data).filter((_, k) => k % 4 !== 3);
      },
      { r, cam: s.camera, dpr: s.dpr },
    );
  const rgbMean = (px) => [0, 1, 2].map((k) => px.filter((_, i) => i % 3 === k).reduce((a, v) => a + v, 0) / (px.length / 3));
  const layerMean = async (s, r) => rgbMean(await layerPixels(s, r));
  const photoMean = (r, on = page) =>
    on.evaluate(async (r) => {
      const image = await createImageBitmap(await (await fetch("/photo")).blob());
      const c = new OffscreenCanvas(image.width, image.height);
      const ctx = c.getContext("2d");
      ctx.drawImage(image, 0, 0);
      const d = ctx.getImageData(Math.round(r.x), Math.round(r.y), Math.round(r.width), Math.round(r.height)).data;
      const m = [0, 0, 0];
      for (let i = 0; i < d.length; i += 4) for (let k = 0; k < 3; k++) m[k] += d[i + k] / (d.length / 4);
      return m;
    }, r);
  const rgbDistance = (a, b) => Math.max(...a.map((v, k) => Math.abs(v - b[k])));
  /** Waits for the picture other than `before` (a src) to load; its src and
   * the RGB of each rect ({x, y, width, height}, picture pixels), row by row. */
  const picture = async (before, rects) => {
    const handle = await page.waitForFunction(
      ({ before, rects }) => {
        const img = document.getElementById("picture");
        if (!img.src || img.src === before || !img.complete || img.naturalWidth === 0) return false;
        const c = new OffscreenCanvas(img.naturalWidth, img.naturalHeight);
        const ctx = c.getContext("2d");
        ctx.drawImage(img, 0, 0);
        const rgb = (r) => Array.from(ctx.getImageData(r.x, r.y, r.width, r.height).data).filter((_, k) => k % 4 !== 3);
        return { src: img.src, size: { width: img.naturalWidth, height: img.naturalHeight }, rects: rects.map(rgb) };
      },
      { before, rects },
      { timeout: 10_000 },
    );
    return handle.jsonValue();
  };
  /** Keeps the picture shown (a blob: URL) beside the screenshots, to look at. */
  const savePicture = async (src, name) => {
    const bytes = await page.evaluate(async (src) => Array.from(new Uint8Array(await (await fetch(src)).arrayBuffer())), src);
    await writeFile(join(shots, name), Uint8Array.from(bytes));
  };
  const meanDifference = (a, b) => a.reduce((sum, v, k) => sum + Math.abs(v - b[k]), 0) / a.length;

  // Open: the default photo, its curves drawn over it.
  await page.goto(url);
  const photoSize = jpegSize(await readFile(photoPath));
  let s = await until("s.connection === 'open' || s.error", "Opened", SLOW);
  assert.equal(s.connection, "open", `opened: ${s.error}`);
  assert.match(s.sessionId, /^[0-9a-f]{32}$/);
  assert.deepEqual(s.photo, photoSize, "the page decoded the daemon's photo");
  assert.ok(s.previewSize.width > 0 && s.previewSize.width <= photoSize.width, `preview ${JSON.stringify(s.previewSize)}`);
  const nose0 = points(s.curves.front.nose);
  assert.ok(nose0.length >= 16, `nose has ${nose0.length} points`);
  assert.ok(s.curves.side.profile, "side curves came with Opened");
  // Opened zoomed to the face: its box centred, filling most of the canvas.
  const face = s.faceBoxes[s.faceIndex];
  const fill = Math.max((face.width * s.camera.scale) / s.box.width, (face.height * s.camera.scale) / s.box.height);
  assert.ok(fill > 0.6 && fill < 0.8, `the face's box fills ${fill.toFixed(2)} of the canvas`);
  const faceCentre = [(face.x + face.width / 2 - s.camera.x) * s.camera.scale, (face.y + face.height / 2 - s.camera.y) * s.camera.scale];
  assert.ok(Math.abs(faceCentre[0] - s.box.width / 2) < 2 && Math.abs(faceCentre[1] - s.box.height / 2) < 2, `the face centred: ${faceCentre}`);
  await page.waitForTimeout(100); // one frame for the canvas
  // The page draws the preview itself (WebGL): unedited, its photo layer is
  // the photo where the camera says (the face box's mean colour).
  assert.equal(s.previewKind, "warp", "WebGL 2 in Chromium: the warp field, no JPEG");
  assert.equal(s.preview, 0, "Opened's warp");
  const facePhoto = await photoMean(face);
  const faceLayer = await layerMean(s, face);
  assert.ok(rgbDistance(facePhoto, faceLayer) < 3, `the layer shows the photo: ${faceLayer} vs ${facePhoto}`);
  const onCurve = await Promise.all(nose0.slice(0, 8).map((p) => pixel(s, p)));
  assert.ok(onCurve.filter(isCurveColour).length >= 6, `nose points drawn in the curve colour: ${JSON.stringify(onCurve)}`);
  await page.screenshot({ path: join(shots, "1-opened.png") });

  // The wheel zooms about the pointer: the photo point under it stays.
  const zoomedAt = await toPage(s);
  const [wx, wy] = zoomedAt(nose0[0]);
  await page.mouse.move(wx, wy);
  await page.mouse.wheel(0, -300);
  s = await until(`s.camera.scale > ${s.camera.scale * 1.5}`, "the wheel's zoom");
  const under = await toPage(s);
  const [ux, uy] = under(nose0[0]);
  assert.ok(Math.hypot(ux - wx, uy - wy) < 2, `the nose point stayed under the pointer: ${[wx, wy]} → ${[ux, uy]}`);
  // Touch pans and pinches (Chromium's own touch points), and draws nothing.
  const cdp = await page.context().newCDPSession(page);
  const touch = (type, pts) => cdp.send("Input.dispatchTouchEvent", { type, touchPoints: pts.map(([x, y], id) => ({ x, y, id })) });
  const beforeTouch = { camera: s.camera, next: s.nextIndex };
  await touch("touchStart", [[wx, wy]]);
  for (let k = 1; k <= 5; k++) await touch("touchMove", [[wx + 8 * k, wy + 4 * k]]);
  await touch("touchEnd", []);
  s = await until(`s.camera.x < ${beforeTouch.camera.x - 1}`, "the touch's pan");
  const panned = (await toPage(s))(nose0[0]);
  assert.ok(Math.hypot(panned[0] - (wx + 40), panned[1] - (wy + 20)) < 2, `the photo followed the finger: ${panned}`);
  const canvasBox = await canvas.boundingBox();
  const [px, py] = [canvasBox.x + s.box.width / 2, canvasBox.y + s.box.height / 2];
  await touch("touchStart", [[px - 50, py], [px + 50, py]]);
  for (let k = 1; k <= 5; k++) await touch("touchMove", [[px - 50 - 10 * k, py], [px + 50 + 10 * k, py]]);
  await touch("touchEnd", []);
  s = await until(`s.camera.scale > ${s.camera.scale * 1.8}`, "the pinch's zoom");
  assert.equal(s.nextIndex, beforeTouch.next, "touch sent no stroke");
  // "fit photo" shows it whole; a stroke on no curve there is refused,
  // named, and the session goes on; "fit face" goes back.
  await page.click("#fit-photo");
  s = await until(`Math.abs(s.camera.scale - Math.min(s.box.width / s.photo.width, s.box.height / s.photo.height)) < 1e-6`, "the whole photo");
  await stroke("draw", [[20, 20], [40, 22], [60, 25], [80, 30]]);
  s = await until("s.lastAnswer === 'refused'", "a refusal");
  assert.equal(s.refusal.code, "BAD_STROKE");
  assert.equal(s.refusal.eventIndex, s.nextIndex - 1, "the refusal names the stroke's StrokeEnd");
  assert.match(await page.textContent("#status"), /refused event \d+ \(BAD_STROKE\)/);
  assert.deepEqual(points(s.curves.front.nose), nose0, "a refused stroke changes nothing");
  // Shown where it was drawn, dashed red, until the next stroke.
  assert.equal(s.refusedStroke, 4);
  await page.waitForTimeout(100);
  const refusedInk = await pixel(s, [60, 25]);
  assert.ok(refusedInk[0] > 200 && refusedInk[1] < 130, `the refused stroke is drawn where it was: ${refusedInk}`);
  await page.click("#fit-face");
  s = await until(`s.camera.scale > ${s.camera.scale * 1.5}`, "the face again");

  // Erase the whole nose 1.5 px inside it, then redraw it 25 % wider and 30 % taller.
  const noseBox = (() => {
    const b = bbox(nose0);
    const xs = nose0.map((p) => p[0]);
    return { x: Math.min(...xs) - 10, y: b.top - 10, width: b.width + 20, height: b.height + 40 };
  })();
  const noseBefore = await layerPixels(s, noseBox);
  const n = nose0.length;
  const cx = nose0.reduce((a, p) => a + p[0], 0) / n;
  const cy = nose0.reduce((a, p) => a + p[1], 0) / n;
  const inset = nose0.map(([x, y]) => {
    const d = Math.hypot(x - cx, y - cy);
    const k = d > 0 ? 1.5 / d : 0;
    return [x + (cx - x) * k, y + (cy - y) * k];
  });
  await stroke("erase", resample([...inset, inset[0]], 3));
  s = await until("s.counts.updated >= 1 && s.unanswered === 0", "the erase's answer");
  assert.equal(s.counts.refused, 1, `the erase applied: ${s.error}`);
  const erased = points(s.curves.front.nose);
  const top = bbox(nose0).top;
  const grown = nose0.map(([x, y]) => [cx + (x - cx) * 1.25, top + (y - top) * 1.3]);
  await stroke("draw", resample([...grown, grown[0]], 3));
  s = await until("s.counts.updated + s.counts.superseded >= 2 && s.unanswered === 0 && s.lastAnswer === 'updated'", "the draw's answer");
  assert.equal(s.counts.refused, 1, `the draw applied: ${s.error}`);
  const drawn = points(s.curves.front.nose);
  const drawnNose = () => drawn;
  const [b0, b1] = [bbox(nose0), bbox(drawn)];
  assert.ok(b1.width > 1.1 * b0.width && b1.height > 1.1 * b0.height, `the nose grew: ${JSON.stringify(b0)} → ${JSON.stringify(b1)}`);
  assert.match(await page.textContent("#status"), /round trip \d+ ms/);
  s = await until(`s.preview !== null && s.preview > 0`, "a warp after the edit");
  await page.waitForTimeout(100);
  const noseMoved = meanDifference(noseBefore, await layerPixels(s, noseBox));
  assert.ok(noseMoved > 4, `the warp moved the photo around the nose: mean |Δ| ${noseMoved.toFixed(2)}`);
  // "before", held: the photo as it was, without curves; let go, the edit again.
  await page.hover("#before");
  await page.mouse.down();
  s = await until("s.before", "before, held");
  await page.waitForTimeout(100);
  const asItWas = meanDifference(noseBefore, await layerPixels(s, noseBox));
  assert.ok(asItWas < 1, `held, the layer is the photo as it was: mean |Δ| ${asItWas.toFixed(2)}`);
  assert.ok(!isCurveColour(await pixel(s, drawnNose()[0])), "no curves over the photo as it was");
  await page.screenshot({ path: join(shots, "2b-before.png") });
  await page.mouse.up();
  s = await until("!s.before", "before, let go");
  await page.waitForTimeout(100);
  const again = meanDifference(noseBefore, await layerPixels(s, noseBox));
  assert.ok(again > 4, `let go, the warp again: mean |Δ| ${again.toFixed(2)}`);
  const trips = { draw: s.roundTripMs };
  await page.screenshot({ path: join(shots, "2-nose-redrawn.png") });

  // The pen's eraser end (a synthetic pen PointerEvent with the eraser
  // button, which the browser cannot emulate) erases whatever the tool;
  // undone at once.
  const penAt = (await toPage(s))(drawn[Math.floor(drawn.length / 2)]);
  const pen = (type, [x, y], buttons) =>
    page.evaluate(
      ({ type, x, y, buttons }) =>
        document.getElementById("canvas").dispatchEvent(
          new PointerEvent(type, { pointerId: 77, pointerType: "pen", isPrimary: true, clientX: x, clientY: y, button: type === "pointerdown" ? 5 : -1, buttons, pressure: 0.6, bubbles: true }),
        ),
      { type, x, y, buttons },
    );
  await page.click("#tool-draw");
  const erasing = s.counts.updated;
  await pen("pointerdown", penAt, 32);
  s = await until("s.drawing", "the pen's stroke");
  assert.equal(s.strokeTool, "ERASE", "the eraser end erases though the tool is draw");
  assert.equal(s.tool, "DRAW");
  for (let k = 1; k <= 5; k++) await pen("pointermove", [penAt[0] + 2 * k, penAt[1] + k], 32);
  await pen("pointerup", [penAt[0] + 10, penAt[1] + 5], 0);
  s = await until(`s.unanswered === 0 && !s.drawing && s.counts.updated + s.counts.refused > ${erasing + 1}`, "the eraser's answer");
  await page.click("#undo");
  s = await until(`s.unanswered === 0 && s.lastAnswer === 'updated' && s.counts.updated > ${s.counts.updated}`, "the eraser undone");
  assert.ok(maxDistance(points(s.curves.front.nose), drawn) < 0.5, "undo gives the drawn nose back");

  // Side view: the profile on paper; then back to the front.
  await page.click("#view-side");
  s = await until("s.view === 'SIDE' && s.unanswered === 0 && s.lastAnswer === 'updated'", "the side view");
  await page.waitForTimeout(100);
  // The caricature in profile, drawn by the page (WebGL) on paper under its
  // curves: paper at the face box's corner, the face just behind the profile.
  assert.ok(s.faceMesh > 1000, `the page has the face mesh: ${s.faceMesh} vertices`);
  const paperAt = await layerPixels(s, { x: face.x + 2, y: face.y + 2, width: 2, height: 2 });
  assert.deepEqual(paperAt.slice(0, 3), [0xf3, 0xef, 0xe6], "the side view draws on paper, not the photo");
  const profile = points(s.curves.side.profile);
  const mid = profile[Math.floor(profile.length / 2)];
  const behind = rgbMean(await layerPixels(s, { x: mid[0] + 15, y: mid[1] - 3, width: 6, height: 6 }));
  assert.ok(rgbDistance(behind, [0xf3, 0xef, 0xe6]) > 25, `the face is drawn behind the profile: ${behind}`);
  await page.screenshot({ path: join(shots, "3-side.png") });
  await page.click("#view-front");
  s = await until("s.view === 'FRONT' && s.unanswered === 0 && s.lastAnswer === 'updated'", "the front view again");
  assert.ok(maxDistance(points(s.curves.front.nose), drawn) < 0.5, "switching views changes no curve");
  // The 3D view: the caricature turned three quarters; a drag turns it on
  // the page alone (no event sent), and the picture changes.
  const sentBefore = s.nextIndex;
  await page.click("#view-3d");
  s = await until("s.showing === 'turn'", "the 3D view");
  await page.waitForTimeout(100);
  const turnedFrom = await layerPixels(s, face);
  await page.screenshot({ path: join(shots, "3b-3d.png") });
  const box3d = await canvas.boundingBox();
  await page.mouse.move(box3d.x + box3d.width / 2, box3d.y + box3d.height / 2);
  await page.mouse.down();
  for (let k = 1; k <= 6; k++) await page.mouse.move(box3d.x + box3d.width / 2 - 20 * k, box3d.y + box3d.height / 2 + 3 * k);
  await page.mouse.up();
  s = await until(`s.orbit.yaw < ${0.6 - 0.9}`, "the drag's turn");
  await page.waitForTimeout(100);
  const turnedTo = meanDifference(turnedFrom, await layerPixels(s, face));
  assert.ok(turnedTo > 8, `turned, the face looks different: mean |Δ| ${turnedTo.toFixed(2)}`);
  assert.equal(s.nextIndex, sentBefore, "turning sends nothing");
  await page.screenshot({ path: join(shots, "3c-3d-turned.png") });
  await page.click("#view-3d");
  s = await until("s.showing === 'sketch'", "back from the 3D view");

  // Undo takes back the draw (the erase remains); redo puts it back.
  await page.click("#undo");
  s = await until(`s.counts.updated >= ${s.counts.updated + 1} && s.unanswered === 0`, "the undo's answer");
  assert.ok(maxDistance(points(s.curves.front.nose), erased) < 0.5, "undo restores the curves before the draw");
  trips.undo = s.roundTripMs;
  await page.click("#redo");
  s = await until(`s.counts.updated >= ${s.counts.updated + 1} && s.unanswered === 0`, "the redo's answer");
  assert.ok(maxDistance(points(s.curves.front.nose), drawn) < 0.5, "redo restores the drawn nose");
  trips.redo = s.roundTripMs;

  // auto: a head start the daemon draws as one edit; one undo takes it back.
  const beforeAuto = { silhouette: points(s.curves.front.silhouette), updated: s.counts.updated };
  await page.fill("#auto-strength", "0.8");
  await page.click("#auto");
  s = await until(`s.unanswered === 0 && s.counts.updated > ${beforeAuto.updated}`, "the auto's answer");
  assert.equal(s.lastAnswer, "updated", `auto applied: ${s.error}`);
  const autoMoved = maxDistance(points(s.curves.front.silhouette), beforeAuto.silhouette);
  assert.ok(autoMoved > 2, `auto moved the silhouette ${autoMoved.toFixed(1)} px`);
  // Within 2 px: the auto's side-view curves move the nose's depth, which
  // shifts its photo position a little where the face is turned.
  const noseKept = maxDistance(points(s.curves.front.nose), drawn);
  assert.ok(noseKept < 2, `the nose the user drew stays theirs: ${noseKept.toFixed(2)} px`);
  await page.waitForTimeout(100);
  await page.screenshot({ path: join(shots, "3d-auto.png") });
  await page.click("#undo");
  s = await until(`s.unanswered === 0 && s.counts.updated > ${beforeAuto.updated + 1}`, "the auto undone");
  assert.ok(maxDistance(points(s.curves.front.silhouette), beforeAuto.silhouette) < 1, "one undo takes the auto back");
  assert.ok(maxDistance(points(s.curves.front.nose), drawn) < 0.5, "and keeps the drawn nose");

  // Create: progress per stage, then the picture at the photo's size.
  await page.click("#create");
  s = await until("s.synthesis && !s.synthesis.running", "the synthesis", SLOW);
  assert.equal(s.synthesis.error, null, "the synthesis succeeded");
  assert.ok(s.synthesis.stages.length >= 3, `stages: ${s.synthesis.stages}`);
  assert.equal(s.synthesis.received, s.synthesis.total);
  assert.deepEqual(s.synthesis.picture.size, photoSize, "Done names the photo's size");
  const progress = await page.locator("#progress li").allTextContents();
  assert.ok(progress.length >= s.synthesis.stages.length, `progress lines: ${progress}`);
  // The result opens large beside the photo, split in the middle; the pen
  // moves the split; downloads: the PNG, a JPEG made at full size, M_c as OBJ.
  assert.equal(s.showing, "result", "the result opens large");
  assert.equal(s.split, 0.5);
  await page.waitForTimeout(100);
  await page.screenshot({ path: join(shots, "4a-result-split.png") });
  const resultBox = await canvas.boundingBox();
  await page.mouse.move(resultBox.x + resultBox.width / 4, resultBox.y + resultBox.height / 2);
  await page.mouse.down();
  await page.mouse.move(resultBox.x + resultBox.width / 4 + 1, resultBox.y + resultBox.height / 2);
  await page.mouse.up();
  s = await until("Math.abs(s.split - 0.25) < 0.01", "the split moved by the pen");
  assert.ok(s.synthesis.picture.mesh, "the OBJ came with the picture");
  const obj = await page.evaluate(async () => (await (await fetch(document.getElementById("download-mesh").href)).text()).slice(0, 2000));
  assert.match(obj, /^v [-\d.]+ [-\d.]+ [-\d.]+/m, "the OBJ download holds vertices");
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#download-jpeg")]);
  const jpegBytes = await readFile(await download.path());
  assert.deepEqual([...jpegBytes.subarray(0, 2)], [0xff, 0xd8], "a JPEG");
  assert.deepEqual(jpegSize(jpegBytes), photoSize, "at the photo's full size");
  const [glbDownload] = await Promise.all([page.waitForEvent("download"), page.click("#download-glb")]);
  const glb = await readFile(await glbDownload.path());
  assert.equal(glb.toString("latin1", 0, 4), "glTF", "a binary glTF");
  const glbJson = JSON.parse(glb.toString("utf8", 20, 20 + glb.readUInt32LE(12)));
  assert.equal(glbJson.accessors[0].count, s.faceMesh, "M_c's vertices");
  assert.equal(glbJson.images[0].mimeType, "image/png", "textured with the picture");
  await page.click("#show-result");
  s = await until("s.showing === 'sketch'", "back to the sketch");
  // Where the refinements must change the picture (the lips' opening), where
  // the ear edit must, and where neither may (the lower right corner's suit and
  // background, far from both).
  const lips = points(s.curves.front.lips_inner);
  const rect = (pts) => {
    const [x0, y0] = [Math.floor(Math.min(...pts.map((p) => p[0]))), Math.floor(Math.min(...pts.map((p) => p[1])))];
    return { x: x0, y: y0, width: Math.ceil(Math.max(...pts.map((p) => p[0]))) - x0, height: Math.ceil(Math.max(...pts.map((p) => p[1]))) - y0 };
  };
  const mouthBox = rect(lips);
  assert.ok(mouthBox.width >= 20 && mouthBox.height >= 5, `the lips' opening ${JSON.stringify(mouthBox)}`);
  // The outer edge of the subject's right ear (left of the face in the
  // photo), and as redrawn sticking out up to 14 px further.
  const bulge = (k) => Math.sin((Math.PI * k) / 40);
  const earTraced = Array.from({ length: 41 }, (_, k) => [345 - 25 * bulge(k), 195 + 2.4 * k]);
  const earRedrawn = earTraced.map(([x, y], k) => [x - 4 - 10 * bulge(k), y]);
  const earBox = rect([...earTraced, ...earRedrawn]);
  assert.ok(earBox.x + earBox.width + 4 * 20 < mouthBox.x, "the ear edit's region (its outlines, a margin of 4× their shift) stays off the mouth");
  const still = { x: photoSize.width - 80, y: photoSize.height - 80, width: 60, height: 60 };
  const plain = await picture("", [mouthBox, earBox, still]);
  assert.deepEqual(plain.size, photoSize, "the picture decodes at the photo's size");
  assert.match((await page.getAttribute("#download", "href")) ?? "", /^blob:/);
  await page.screenshot({ path: join(shots, "4-created.png") });
  const plainTotalMs = s.synthesis.picture.totalMs;

  // The mouth template: sent through Send like any edit, answered Updated, shown by the menu.
  const edits = s.counts.updated;
  assert.equal(s.mouthFilled, false, "obama.jpg's smile keeps its own teeth under auto");
  await page.selectOption("#mouth", "astronaut");
  s = await until(`s.counts.updated + s.counts.superseded > ${edits} && s.unanswered === 0`, "the mouth template's answer");
  assert.equal(s.lastAnswer, "updated", `the template applied: ${s.error}`);
  assert.equal(s.mouth, "astronaut");
  assert.equal(await page.inputValue("#mouth"), "astronaut");
  assert.equal(s.mouthFilled, true, "a chosen template fills the mouth, and the page's preview shows it");
  assert.ok(maxDistance(points(s.curves.front.nose), drawn) < 0.5, "a refinement changes no curve");

  // The ear: traced, then redrawn, with the ear tool; no stroke goes to the sketch engine.
  const before = s.nextIndex;
  await stroke("ear", earTraced);
  await stroke("ear", earRedrawn);
  s = await until(`s.counts.updated + s.counts.superseded > ${edits + 1} && s.unanswered === 0`, "the ear edit's answer");
  assert.equal(s.lastAnswer, "updated", `the ear edit applied: ${s.error}`);
  assert.equal(s.nextIndex, before + 1, "two ear strokes are one event");
  assert.ok(s.ear.traced.length >= 2 && s.ear.traced.length <= 200 && s.ear.redrawn.length >= 2, `ear outlines: ${s.ear.traced.length}, ${s.ear.redrawn.length}`);
  assert.ok(Math.abs(s.ear.traced[0].x - earTraced[0][0]) < 2 && Math.abs(s.ear.redrawn[0].x - earRedrawn[0][0]) < 2, "the outlines in photo pixels");
  await page.waitForTimeout(100);
  const faint = await pixel(s, earRedrawn[20]);
  assert.ok(faint[0] > 150 && faint[2] > 120, `the redrawn outline is drawn over the photo: ${faint}`);
  await page.screenshot({ path: join(shots, "5-refined.png") });

  // Create again: the refinement stage runs, the picture keeps the photo's
  // size, and differs from the plain one at the mouth and the ear, not elsewhere.
  await page.click("#create");
  s = await until("s.synthesis && !s.synthesis.running && (s.synthesis.error || s.synthesis.stages.includes('refinement'))", "the refined synthesis", SLOW);
  assert.equal(s.synthesis.error, null, "the refined synthesis succeeded");
  assert.deepEqual(s.synthesis.picture.size, photoSize);
  const refined = await picture(plain.src, [mouthBox, earBox, still]);
  assert.deepEqual(refined.size, photoSize, "the refined picture decodes at the photo's size");
  const [mouthDiff, earDiff, stillDiff] = refined.rects.map((r, k) => meanDifference(r, plain.rects[k]));
  // Another person's teeth in the opening.
  assert.ok(mouthDiff > 4, `the mouth template changed the lips' opening: mean |Δ| ${mouthDiff.toFixed(2)}`);
  assert.ok(earDiff > 1, `the ear edit changed the ear: mean |Δ| ${earDiff.toFixed(2)}`);
  assert.ok(stillDiff < 0.5, `away from both the pictures agree: mean |Δ| ${stillDiff.toFixed(2)}`);
  await page.screenshot({ path: join(shots, "6-refined-created.png") });
  await savePicture(plain.src, "picture-plain.png");
  await savePicture(refined.src, "picture-refined.png");

  // "clear ear" sends an empty EarEdit, answered; the outlines leave the canvas.
  await page.click("#ear-clear");
  s = await until(`s.ear === null && s.unanswered === 0 && s.counts.updated + s.counts.superseded > ${edits + 2}`, "the cleared ear's answer");
  assert.equal(s.lastAnswer, "updated", `the ear cleared: ${s.error}`);
  // For the record, not asserted: what a person at this page waited.
  console.log(
    `round trips (pen lift or click to answer, ms): ${JSON.stringify(trips)}; synthesis ${plainTotalMs.toFixed(0)} ms, refined ${s.synthesis.picture.totalMs.toFixed(0)} ms; ` +
      `refined vs plain, mean |Δ| per channel: mouth ${mouthDiff.toFixed(1)}, ear ${earDiff.toFixed(1)}, elsewhere ${stillDiff.toFixed(2)}`,
  );

  // A reload takes the session up again (its tab kept it): the same
  // session, every edit in it.
  const kept = { id: s.sessionId, nose: points(s.curves.front.nose) };
  await page.reload();
  s = await until("s.connection === 'open' || s.error", "the session taken up after a reload", SLOW);
  assert.equal(s.connection, "open", `resumed: ${s.error}`);
  assert.equal(s.sessionId, kept.id, "the reload resumed the same session");
  assert.ok(maxDistance(points(s.curves.front.nose), kept.nose) < 0.5, "with its drawn nose");
  assert.match(s.message, /taken up/);
  s = await until("s.preview === 0", "the resumed session's preview (sent with Opened)");
  assert.equal(s.mouth, "astronaut", "the resumed session's mouth template (sent with Opened)");
  assert.equal(s.mouthFilled, true, "and that it fills the mouth");
  assert.equal(await page.inputValue("#mouth"), "astronaut", "shown by the menu");
  assert.equal(s.ear, null, "its ear edit, cleared before the reload");
  await page.screenshot({ path: join(shots, "7-reloaded.png") });

  // Closing the tab sends no End: the session waits out the detach grace
  // (for a reload), then ends, its journal deleted.
  const sessionDir = join(journal, s.sessionId);
  await stat(sessionDir);
  await page.close();
  const closed = Date.now();
  await new Promise((r) => setTimeout(r, 1000));
  await stat(sessionDir).catch(() => assert.fail("the session ended at once, before its grace"));
  let gone = false;
  while (!gone && Date.now() - closed < (GRACE_S + 15) * 1000) {
    gone = await stat(sessionDir).then(() => false, () => true);
    if (!gone) await new Promise((r) => setTimeout(r, 250));
  }
  assert.ok(gone, `the closed tab's session ended within its grace (${GRACE_S} s) and a margin`);
  assert.ok(Date.now() - closed >= (GRACE_S - 1) * 1000, "not before its grace");

  // A group photo picked: shown whole with every face's box until a finger
  // taps one, which opens that face and zooms to it.
  const group = await browser.newPage({ viewport: { width: 1280, height: 900 }, deviceScaleFactor: 1 });
  group.on("pageerror", (e) => failures.push(`group page error: ${e.message}`));
  const groupState = async () => JSON.parse((await group.textContent("#state")) || "{}");
  const groupUntil = async (predicate, what) => {
    await group.waitForFunction((p) => new Function("s", `return ${p}`)(JSON.parse(document.getElementById("state").textContent || "{}")), predicate, { timeout: SLOW, polling: 50 }).catch(async (e) => {
      throw new Error(`waiting for ${what} (${predicate}): ${e.message}\nstate: ${JSON.stringify(await groupState()).slice(0, 600)}`);
    });
    return groupState();
  };
  await group.goto(url);
  await groupUntil("s.connection === 'open'", "the default photo");
  await group.setInputFiles("#file", groupPhoto);
  s = await groupUntil("s.connection === 'open' && s.photo.width === 1600", "the group photo open");
  assert.ok(s.choosing && s.faces >= 5, `choosing among ${s.faces} faces`);
  assert.ok(Math.abs(s.camera.scale - Math.min(s.box.width / 1600, s.box.height / 1000)) < 1e-6, `shown whole: ${JSON.stringify([s.camera, s.box])}`);
  assert.match(await group.textContent("#status"), /faces: tap one/);
  await group.waitForTimeout(100);
  await group.screenshot({ path: join(shots, "8-group-choosing.png") });
  const boxes = await group.evaluate(() => JSON.parse(document.getElementById("state").textContent).faceBoxes);
  const tapped = boxes[1];
  const groupCanvas = await group.locator("#canvas").boundingBox();
  const at = [groupCanvas.x + (tapped.x + tapped.width / 2 - s.camera.x) * s.camera.scale, groupCanvas.y + (tapped.y + tapped.height / 2 - s.camera.y) * s.camera.scale];
  const groupCdp = await group.context().newCDPSession(group);
  await groupCdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: [{ x: at[0], y: at[1] }] });
  await groupCdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
  s = await groupUntil("s.connection === 'open' && s.faceIndex === 1 && !s.choosing", "face 2 opened by a tap");
  const zoomedFill = Math.max((tapped.width * s.camera.scale) / s.box.width, (tapped.height * s.camera.scale) / s.box.height);
  assert.ok(zoomedFill > 0.6 && zoomedFill < 0.8, `the tapped face's box fills ${zoomedFill.toFixed(2)} of the canvas`);
  await group.waitForTimeout(100);
  await group.screenshot({ path: join(shots, "9-group-face-2.png") });
  await group.close();

  // Without WebGL 2 (a browser that has none): the daemon's JPEG previews,
  // of the part of the photo the canvas shows once the camera stops.
  const bare = await browser.newPage({ viewport: { width: 1280, height: 900 }, deviceScaleFactor: 1 });
  bare.on("pageerror", (e) => failures.push(`page error (no WebGL): ${e.message}`));
  await bare.addInitScript(() => {
    const get = HTMLCanvasElement.prototype.getContext;
    HTMLCanvasElement.prototype.getContext = function (kind, ...rest) {
      return kind === "webgl2" ? null : get.call(this, kind, ...rest);
    };
  });
  await bare.goto(url);
  await bare.waitForFunction(
    () => {
      const s = JSON.parse(document.getElementById("state").textContent || "{}");
      return s.connection === "open" && s.previewRegion !== null && s.preview >= 1;
    },
    null,
    { timeout: SLOW, polling: 50 },
  );
  s = JSON.parse((await bare.textContent("#state")) || "{}");
  assert.equal(s.previewKind, "jpeg", "no WebGL 2: JPEG previews");
  const plainFace = s.faceBoxes[s.faceIndex];
  const region = s.previewRegion;
  assert.ok(
    region.x <= plainFace.x && region.y <= plainFace.y && region.x + region.width >= plainFace.x + plainFace.width && region.y + region.height >= plainFace.y + plainFace.height,
    `the preview's region ${JSON.stringify(region)} holds the face ${JSON.stringify(plainFace)}`,
  );
  assert.ok(region.width < photoSize.width || region.height < photoSize.height, "of the zoomed part, not the whole photo");
  await bare.waitForTimeout(100);
  // The canvas shows the photo there (unedited): the face's mean colour.
  const canvasFace = await bare.evaluate(
    ({ r, cam, dpr }) => {
      const c = document.getElementById("canvas");
      const at = (v, origin) => Math.round((v - origin) * cam.scale * dpr);
      const d = c.getContext("2d").getImageData(at(r.x, cam.x), at(r.y, cam.y), Math.round(r.width * cam.scale * dpr), Math.round(r.height * cam.scale * dpr)).data;
      const m = [0, 0, 0];
      for (let i = 0; i < d.length; i += 4) for (let k = 0; k < 3; k++) m[k] += d[i + k] / (d.length / 4);
      return m;
    },
    { r: plainFace, cam: s.camera, dpr: s.dpr },
  );
  const photoFace = await photoMean(plainFace, bare);
  assert.ok(rgbDistance(canvasFace, photoFace) < 12, `the JPEG preview over the face ${canvasFace} against the photo ${photoFace}`);
  await bare.screenshot({ path: join(shots, "10-no-webgl-jpeg-preview.png") });
  await bare.close();
} catch (e) {
  failures.push(e.stack ?? String(e));
} finally {
  await browser.close();
}
if (failures.length > 0) {
  console.error(failures.join("\n"));
  console.log("tablet: 0 passed, 1 failed");
  process.exit(1);
}
console.log("tablet: 1 passed, 0 failed");

// The one place that does I/O: the daemon (gRPC-Web on the page's own
// origin), files, image decoding and animation frames. It carries out the
// reducer's effects and reports what happened as actions.

import { create } from "@bufbuild/protobuf";
import { type Client, Code, ConnectError, createClient, type Interceptor } from "@connectrpc/connect";
import { createGrpcWebTransport } from "@connectrpc/connect-web";
import { Caric, type ClientEvent, ImageFormat, SendRequestSchema } from "./gen/caricshop/v1/caricshop_pb";
import { caricatureGlb } from "./gltf";
import type { Action, Effect, Numbered, Saved } from "./state";

/** Where a tab keeps its session on the daemon's photo for a reload
 * (sessionStorage: this tab only, gone with it). */
const SAVED = "caricshop.session";
/** How long the camera stays still before JPEG previews follow it, ms. */
const SETTLE_MS = 150;

type Dispatch = (action: Action) => void;

export class Link {
  private readonly caric: Client<typeof Caric>;
  private attached: Attached | null = null;
  private synthesis: AbortController | null = null;
  private frameAsked = false;
  private settling: ReturnType<typeof setTimeout> | undefined;
  /** The photo is the daemon's own (`/photo`), which a reload loads again. */
  private daemonPhoto = false;

  constructor(private readonly dispatch: Dispatch) {
    // Off loopback the daemon wants a bearer token: the page's address
    // carries it as `#token=…` (a fragment never reaches a server or its logs).
    const token = pageToken();
    const bearer: Interceptor = (next) => (request) => {
      if (token) request.header.set("authorization", `Bearer ${token}`);
      return next(request);
    };
    this.caric = createClient(Caric, createGrpcWebTransport({ baseUrl: location.origin, interceptors: [bearer] }));
  }

  perform(effect: Effect): void {
    switch (effect.kind) {
      case "loadPhoto":
        void this.loadPhoto(effect.file);
        return;
      case "attach":
        // A new session lets the old stream go (its End, sent just before,
        // delivered first) and its synthesis.
        this.attached?.release();
        this.synthesis?.abort();
        this.attached = new Attached(this.caric, this.dispatch, effect.event);
        return;
      case "save":
        if (effect.saved && this.daemonPhoto) sessionStorage.setItem(SAVED, JSON.stringify(effect.saved));
        else sessionStorage.removeItem(SAVED);
        return;
      case "send":
        this.attached?.send(effect.events);
        return;
      case "decodePreview": {
        const { jpeg, eventIndex } = effect;
        createImageBitmap(new Blob([jpeg as BlobPart], { type: "image/jpeg" })).then(
          (image) => this.dispatch({ kind: "preview", image, eventIndex }),
          // A frame that does not decode is skipped; the next one replaces it.
          () => undefined,
        );
        return;
      }
      case "settlePreview":
        clearTimeout(this.settling);
        this.settling = setTimeout(() => this.dispatch({ kind: "previewSettled" }), SETTLE_MS);
        return;
      case "frame":
        if (this.frameAsked) return;
        this.frameAsked = true;
        requestAnimationFrame(() => {
          this.frameAsked = false;
          this.dispatch({ kind: "frame" });
        });
        return;
      case "saveJpeg":
        void this.saveJpeg(effect.image, effect.name);
        return;
      case "saveGlb":
        void this.saveGlb(effect);
        return;
      case "synthesize":
        this.synthesis?.abort();
        this.synthesis = new AbortController();
        void this.synthesize(effect.sessionId, effect.token, this.synthesis.signal);
        return;
    }
  }

  /** `image` at its full size as a JPEG file the browser downloads. */
  private async saveJpeg(image: ImageBitmap, name: string): Promise<void> {
    const canvas = new OffscreenCanvas(image.width, image.height);
    canvas.getContext("2d")?.drawImage(image, 0, 0);
    download(await canvas.convertToBlob({ type: "image/jpeg", quality: 0.92 }), name);
  }

  /** The 3D caricature as a GLB file the browser downloads. */
  private async saveGlb(e: Extract<Effect, { kind: "saveGlb" }>): Promise<void> {
    const png = new Uint8Array(await (await fetch(e.url)).arrayBuffer());
    download(new Blob([caricatureGlb(e.mesh, e.xyz, png, e.size) as BlobPart], { type: "model/gltf-binary" }), e.name);
  }

  private async loadPhoto(file: File | null): Promise<void> {
    try {
      const bytes = file ? new Uint8Array(await file.arrayBuffer()) : await fetchPhoto();
      const image = await createImageBitmap(new Blob([bytes as BlobPart]));
      this.daemonPhoto = !file;
      const saved = file ? null : savedSession();
      this.dispatch({ kind: "photo", photo: { bytes, image, size: { width: image.width, height: image.height } }, saved });
    } catch (e) {
      this.dispatch({ kind: "photoFailed", error: e instanceof PhotoError ? e.message : `the photo does not decode: ${describe(e)}` });
    }
  }

  /** Progress per stage, then the picture's chunks placed by offset, then
   * M_c's (OBJ). */
  private async synthesize(sessionId: string, token: string, signal: AbortSignal): Promise<void> {
    const picture = new Assembly("picture");
    const mesh = new Assembly("mesh");
    try {
      for await (const p of this.caric.synthesize({ sessionId, token, format: ImageFormat.PNG, includeMesh: true }, { signal })) {
        switch (p.progress.case) {
          case "stageDone":
            this.dispatch({ kind: "synthStage", stage: p.progress.value.stage, ms: p.progress.value.ms });
            break;
          case "picture":
            picture.add(p.progress.value);
            this.dispatch({ kind: "synthBytes", received: picture.received, total: picture.total });
            break;
          case "mesh":
            mesh.add(p.progress.value);
            break;
          case "done": {
            const done = p.progress.value;
            const png = picture.whole();
            if (!png) throw new Error("the synthesis sent no picture");
            const blob = new Blob([png as BlobPart], { type: "image/png" });
            const image = await createImageBitmap(blob);
            const url = URL.createObjectURL(blob);
            const obj = mesh.whole();
            const meshUrl = obj ? URL.createObjectURL(new Blob([obj as BlobPart], { type: "model/obj" })) : null;
            const size = { width: done.pictureSize?.width ?? 0, height: done.pictureSize?.height ?? 0 };
            this.dispatch({ kind: "synthDone", url, image, size, totalMs: done.totalMs, meshUrl });
            return;
          }
          case undefined:
            break;
        }
      }
      throw new Error("the synthesis ended before Done");
    } catch (e) {
      if (!signal.aborted) this.dispatch({ kind: "synthFailed", error: describe(e) });
    }
  }
}

/** One Attach stream's session: its answers, and the events after its
 * first, sent in order with one Send in flight at a time. */
class Attached {
  private readonly abort = new AbortController();
  private session: { id: string; token: string } | null = null;
  private queue: Numbered[] = [];
  private sending = false;
  /** Let go: nothing more is reported, and once what was queued is
   * delivered the stream is dropped. */
  private ending = false;

  constructor(
    private readonly caric: Client<typeof Caric>,
    private readonly dispatch: Dispatch,
    first: ClientEvent,
  ) {
    void this.listen(first);
  }

  /** Stops reporting; the stream is dropped once its queue (the End the
   * reducer sent last) is delivered, at once if nothing is queued. */
  release(): void {
    this.ending = true;
    if (this.queue.length === 0 && !this.sending) this.abort.abort();
  }

  send(events: Numbered[]): void {
    if (this.ending) return;
    this.queue.push(...events);
    void this.pump();
  }

  private async listen(first: ClientEvent): Promise<void> {
    const signal = this.abort.signal;
    try {
      for await (const event of this.caric.attach(first, { signal })) {
        if (event.event.case === "opened") {
          this.session = { id: event.event.value.sessionId, token: event.event.value.token };
          void this.pump();
        }
        if (!this.ending) this.dispatch({ kind: "server", event, at: performance.now() });
      }
      if (!signal.aborted && !this.ending) this.dispatch({ kind: "streamEnded", error: null });
    } catch (e) {
      if (!signal.aborted && !this.ending) this.dispatch({ kind: "streamEnded", error: `the drawing stream broke: ${describe(e)}` });
    }
  }

  /** Sends everything queued as one batch once the previous Send is done;
   * events wait here until Opened names the session. */
  private async pump(): Promise<void> {
    if (this.sending || !this.session || this.queue.length === 0 || this.abort.signal.aborted) return;
    const batch = this.queue.splice(0);
    this.sending = true;
    try {
      const request = create(SendRequestSchema, {
        sessionId: this.session.id,
        token: this.session.token,
        firstEventIndex: BigInt(batch[0].index),
        events: batch.map((n) => n.event),
      });
      await this.caric.send(request, { signal: this.abort.signal });
    } catch (e) {
      if (!this.abort.signal.aborted && !this.ending) this.dispatch({ kind: "sendFailed", error: describe(e) });
    } finally {
      this.sending = false;
    }
    // End delivered (or not deliverable): the stream is let go.
    if (this.ending && this.queue.length === 0) {
      this.abort.abort();
      return;
    }
    void this.pump();
  }
}

class PhotoError extends Error {}

/** `blob` as a file the browser downloads, named `name`. */
function download(blob: Blob, name: string): void {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/** A whole put together from Chunks placed by offset. */
class Assembly {
  private bytes: Uint8Array | null = null;
  received = 0;

  constructor(private readonly what: string) {}

  add(chunk: { offset: bigint; totalBytes: bigint; data: Uint8Array }): void {
    const total = Number(chunk.totalBytes);
    this.bytes ??= new Uint8Array(total);
    const at = Number(chunk.offset);
    if (this.bytes.length !== total || at + chunk.data.length > total) throw new Error(`${this.what} chunk ${at}+${chunk.data.length} outside its ${total} bytes`);
    this.bytes.set(chunk.data, at);
    this.received += chunk.data.length;
  }

  get total(): number {
    return this.bytes?.length ?? 0;
  }

  /** The whole, if any came; an error if it came in part. */
  whole(): Uint8Array | null {
    if (this.bytes && this.received !== this.bytes.length) throw new Error(`the ${this.what} came incomplete: ${this.received} of ${this.bytes.length} bytes`);
    return this.bytes;
  }
}

/** The session this tab saved for a reload, if any. */
function savedSession(): Saved | null {
  try {
    const saved = JSON.parse(sessionStorage.getItem(SAVED) ?? "null");
    return typeof saved?.sessionId === "string" && typeof saved?.token === "string" ? { sessionId: saved.sessionId, token: saved.token } : null;
  } catch {
    return null;
  }
}

/** The bearer token the page's address carries as `#token=…`, if any. */
function pageToken(): string | null {
  return new URLSearchParams(location.hash.slice(1)).get("token");
}

async function fetchPhoto(): Promise<Uint8Array> {
  // The photo is behind the token too.
  const token = pageToken();
  const response = await fetch("/photo", token ? { headers: { authorization: `Bearer ${token}` } } : {});
  if (response.status === 404) throw new PhotoError("the daemon has no default photo: pick one");
  if (!response.ok) throw new PhotoError(`GET /photo: ${response.status} ${response.statusText}`);
  return new Uint8Array(await response.arrayBuffer());
}

function describe(e: unknown): string {
  if (e instanceof ConnectError && e.code === Code.Unauthenticated) return `${e.message}: open the page as ${location.origin}/#token=TOKEN`;
  if (e instanceof ConnectError) return e.message;
  return e instanceof Error ? e.message : String(e);
}

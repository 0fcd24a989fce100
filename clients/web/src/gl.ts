// The photo layer in WebGL 2: the photo, and over it the preview's warp
// (warp.ts's triangles, rest points as texture coordinates), drawn through
// the page's camera at the screen's pixel density. The curves are drawn
// above it on the 2D canvas.

import type { Camera, Size } from "./camera";
import type { FaceDraw } from "./face";
import type { WarpMesh } from "./warp";

const VERTEX = `#version 300 es
in vec2 a_pos;
in vec2 a_rest;
uniform vec2 u_origin;
uniform float u_scale;
uniform vec2 u_box;
uniform vec2 u_photo;
out vec2 v_uv;
void main() {
  vec2 css = (a_pos - u_origin) * u_scale;
  vec2 ndc = css / u_box * 2.0 - 1.0;
  gl_Position = vec4(ndc.x, -ndc.y, 0.0, 1.0);
  v_uv = a_rest / u_photo;
}`;

const FRAGMENT = `#version 300 es
precision highp float;
in vec2 v_uv;
uniform sampler2D u_photo_texture;
out vec4 colour;
void main() {
  colour = texture(u_photo_texture, v_uv);
}`;

// The 3D face: M_c turned by the view about the face's centre, through the
// page's camera; textured from the photo where M faced its camera, a skin
// tone elsewhere, lit from the viewer.
const FACE_VERTEX = `#version 300 es
in vec3 a_xyz;
in vec3 a_normal;
in vec2 a_photo;
in float a_seen;
uniform mat3 u_axes;
uniform vec3 u_centre;
uniform mat3 u_view;
uniform vec2 u_origin;
uniform float u_scale;
uniform vec2 u_box;
uniform vec2 u_photo;
uniform float u_depth;
out vec2 v_uv;
out float v_seen;
out float v_light;
void main() {
  vec3 q = u_view * (transpose(u_axes) * (a_xyz - u_centre));
  vec2 css = (u_centre.xy + q.xy - u_origin) * u_scale;
  vec2 ndc = css / u_box * 2.0 - 1.0;
  gl_Position = vec4(ndc.x, -ndc.y, q.z / u_depth, 1.0);
  v_uv = a_photo / u_photo;
  v_seen = a_seen;
  v_light = max(0.0, -(u_view * (transpose(u_axes) * a_normal)).z);
}`;

const FACE_FRAGMENT = `#version 300 es
precision highp float;
in vec2 v_uv;
in float v_seen;
in float v_light;
uniform sampler2D u_photo_texture;
uniform vec3 u_skin;
out vec4 colour;
void main() {
  vec3 base = mix(u_skin, texture(u_photo_texture, v_uv).rgb, v_seen);
  colour = vec4(base * (0.45 + 0.55 * v_light), 1.0);
}`;

/** The side and 3D views' paper (as view.ts's SIDE_PAPER), and the face's
 * colour where the photo did not see it. */
const PAPER = [0xf3 / 255, 0xef / 255, 0xe6 / 255, 1] as const;
const SKIN = [0.78, 0.62, 0.52] as const;

/** The canvas beyond the photo's edge (as view.ts's OUTSIDE). */
const OUTSIDE = [0x11 / 255, 0x11 / 255, 0x11 / 255, 1] as const;

interface Buffers {
  positions: WebGLBuffer;
  rest: WebGLBuffer;
  indices: WebGLBuffer;
  count: number;
}

export class PhotoLayer {
  private readonly program: WebGLProgram;
  private texture: WebGLTexture | null = null;
  private photo: { image: ImageBitmap; size: Size } | null = null;
  private whole: Buffers | null = null;
  private warp: { mesh: WarpMesh; buffers: Buffers } | null = null;
  private last: { image: ImageBitmap; mesh: WarpMesh | FaceDraw | null; camera: Camera; box: Size; dpr: number; view?: Float32Array } | null = null;
  private readonly faceProgram: WebGLProgram;
  private face: { draw: FaceDraw; buffers: WebGLBuffer[]; indices: WebGLBuffer; count: number } | null = null;

  /** The layer on `canvas`, or null where WebGL 2 is not to be had (the
   * page then asks the daemon for JPEG previews). */
  static create(canvas: HTMLCanvasElement): PhotoLayer | null {
    // Kept after compositing so that a test (or a screenshot) reads what is shown.
    const gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: true, premultipliedAlpha: false });
    if (!gl) return null;
    try {
      return new PhotoLayer(gl);
    } catch {
      return null;
    }
  }

  /** The longest photo side its textures hold. */
  readonly maxTexture: number;

  private constructor(private readonly gl: WebGL2RenderingContext) {
    this.program = link(gl, VERTEX, FRAGMENT);
    this.faceProgram = link(gl, FACE_VERTEX, FACE_FRAGMENT);
    this.maxTexture = gl.getParameter(gl.MAX_TEXTURE_SIZE) as number;
  }

  /** Draws `photo` (its pixels `size`), warped by `mesh` where given, the
   * photo point `camera` names at the top-left of the `box` (CSS px). */
  draw(photo: { image: ImageBitmap; size: Size }, mesh: WarpMesh | null, camera: Camera, box: Size, dpr: number): void {
    // A stroke redraws the curves above every frame; the photo only when it,
    // its warp or the camera changed.
    const last = this.last;
    if (last && last.image === photo.image && last.mesh === mesh && last.camera === camera && last.box === box && last.dpr === dpr) return;
    this.last = { image: photo.image, mesh, camera, box, dpr };
    const gl = this.gl;
    this.begin(photo, box, dpr);
    gl.useProgram(this.program);
    const at = (name: string) => gl.getUniformLocation(this.program, name);
    gl.uniform2f(at("u_origin"), camera.x, camera.y);
    gl.uniform1f(at("u_scale"), camera.scale);
    gl.uniform2f(at("u_box"), box.width, box.height);
    gl.uniform2f(at("u_photo"), photo.size.width, photo.size.height);
    gl.uniform1i(at("u_photo_texture"), 0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    if (this.whole) this.triangles(this.whole);
    if (mesh) {
      if (this.warp?.mesh !== mesh) {
        if (this.warp) this.release(this.warp.buffers);
        this.warp = { mesh, buffers: this.buffers(mesh) };
      }
      this.triangles(this.warp.buffers);
    }
  }

  /** The face `face` turned by `view` (column-major 3×3 on the face's own
   * axes) on paper over the photo's frame, through the camera. */
  drawFace(photo: { image: ImageBitmap; size: Size }, face: FaceDraw, view: Float32Array, camera: Camera, box: Size, dpr: number): void {
    const last = this.last;
    if (last && last.image === photo.image && last.mesh === face && last.view === view && last.camera === camera && last.box === box && last.dpr === dpr) return;
    this.last = { image: photo.image, mesh: face, camera, box, dpr, view };
    const gl = this.gl;
    this.begin(photo, box, dpr);
    // Paper over the photo's frame, as the side curves are drawn on.
    const x0 = Math.round(-camera.x * camera.scale * dpr);
    const y0 = Math.round(-camera.y * camera.scale * dpr);
    const pw = Math.round(photo.size.width * camera.scale * dpr);
    const ph = Math.round(photo.size.height * camera.scale * dpr);
    gl.enable(gl.SCISSOR_TEST);
    gl.scissor(x0, (gl.canvas as HTMLCanvasElement).height - (y0 + ph), pw, ph);
    gl.clearColor(...PAPER);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.disable(gl.SCISSOR_TEST);
    if (this.face?.draw !== face) this.faceBuffers(face);
    const program = this.faceProgram;
    gl.useProgram(program);
    const at = (name: string) => gl.getUniformLocation(program, name);
    gl.uniformMatrix3fv(at("u_axes"), false, face.axes);
    gl.uniform3fv(at("u_centre"), face.centre);
    gl.uniformMatrix3fv(at("u_view"), false, view);
    gl.uniform2f(at("u_origin"), camera.x, camera.y);
    gl.uniform1f(at("u_scale"), camera.scale);
    gl.uniform2f(at("u_box"), box.width, box.height);
    gl.uniform2f(at("u_photo"), photo.size.width, photo.size.height);
    gl.uniform1f(at("u_depth"), 4 * Math.max(photo.size.width, photo.size.height));
    gl.uniform3f(at("u_skin"), ...SKIN);
    gl.uniform1i(at("u_photo_texture"), 0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    const f = this.face;
    if (!f) return;
    const names = ["a_xyz", "a_normal", "a_photo", "a_seen"];
    const sizes = [3, 3, 2, 1];
    names.forEach((name, k) => {
      const loc = gl.getAttribLocation(program, name);
      gl.bindBuffer(gl.ARRAY_BUFFER, f.buffers[k]);
      gl.enableVertexAttribArray(loc);
      // M on the photo is three floats a vertex; its x, y are the texture's.
      gl.vertexAttribPointer(loc, sizes[k], gl.FLOAT, false, name === "a_photo" ? 12 : 0, 0);
    });
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, f.indices);
    gl.enable(gl.DEPTH_TEST);
    gl.drawElements(gl.TRIANGLES, f.count, gl.UNSIGNED_INT, 0);
    gl.disable(gl.DEPTH_TEST);
    for (const name of names) gl.disableVertexAttribArray(gl.getAttribLocation(program, name));
  }

  /** The canvas at the box's device size, the photo's texture current,
   * cleared to the colour beyond the photo. */
  private begin(photo: { image: ImageBitmap; size: Size }, box: Size, dpr: number): void {
    const gl = this.gl;
    const canvas = gl.canvas as HTMLCanvasElement;
    const w = Math.max(1, Math.round(box.width * dpr));
    const h = Math.max(1, Math.round(box.height * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
      canvas.style.width = `${box.width}px`;
      canvas.style.height = `${box.height}px`;
    }
    if (this.photo?.image !== photo.image) this.upload(photo);
    gl.viewport(0, 0, w, h);
    gl.clearColor(...OUTSIDE);
    gl.clearDepth(1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  }

  private faceBuffers(face: FaceDraw): void {
    const gl = this.gl;
    if (this.face) {
      for (const b of this.face.buffers) gl.deleteBuffer(b);
      gl.deleteBuffer(this.face.indices);
    }
    const buffers = [face.xyz, face.normals, face.photo, face.seen].map((data) => bufferOf(gl, gl.ARRAY_BUFFER, data));
    const indices = bufferOf(gl, gl.ELEMENT_ARRAY_BUFFER, face.triangles);
    this.face = { draw: face, buffers, indices, count: face.triangles.length };
  }

  /** The photo as a mipmapped texture (a zoomed-out photo is not aliased),
   * and its whole frame as two triangles. */
  private upload(photo: { image: ImageBitmap; size: Size }): void {
    const gl = this.gl;
    if (this.texture) gl.deleteTexture(this.texture);
    this.texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, gl.RGBA, gl.UNSIGNED_BYTE, photo.image);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    const { width: pw, height: ph } = photo.size;
    const corners = new Float32Array([0, 0, pw, 0, pw, ph, 0, ph]);
    if (this.whole) this.release(this.whole);
    this.whole = this.buffers({ positions: corners, rest: corners, indices: new Uint32Array([0, 1, 2, 0, 2, 3]) });
    this.photo = photo;
  }

  private buffers(mesh: WarpMesh): Buffers {
    const gl = this.gl;
    return {
      positions: bufferOf(gl, gl.ARRAY_BUFFER, mesh.positions),
      rest: bufferOf(gl, gl.ARRAY_BUFFER, mesh.rest),
      indices: bufferOf(gl, gl.ELEMENT_ARRAY_BUFFER, mesh.indices),
      count: mesh.indices.length,
    };
  }

  private release(b: Buffers): void {
    this.gl.deleteBuffer(b.positions);
    this.gl.deleteBuffer(b.rest);
    this.gl.deleteBuffer(b.indices);
  }

  private triangles(b: Buffers): void {
    const gl = this.gl;
    for (const [name, buffer] of [["a_pos", b.positions], ["a_rest", b.rest]] as const) {
      const loc = gl.getAttribLocation(this.program, name);
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    }
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, b.indices);
    gl.drawElements(gl.TRIANGLES, b.count, gl.UNSIGNED_INT, 0);
    for (const name of ["a_pos", "a_rest"]) gl.disableVertexAttribArray(gl.getAttribLocation(this.program, name));
  }
}

/** `data` in a new buffer bound at `target` (vertex data or indices). */
function bufferOf(gl: WebGL2RenderingContext, target: number, data: Float32Array | Uint32Array): WebGLBuffer {
  const b = gl.createBuffer();
  gl.bindBuffer(target, b);
  gl.bufferData(target, data, gl.STATIC_DRAW);
  return b;
}

function link(gl: WebGL2RenderingContext, vertex: string, fragment: string): WebGLProgram {
  const shader = (type: number, source: string) => {
    const s = gl.createShader(type);
    if (!s) throw new Error("no shader");
    gl.shaderSource(s, source);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`shader: ${gl.getShaderInfoLog(s)}`);
    return s;
  };
  const program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER, vertex));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER, fragment));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(`program: ${gl.getProgramInfoLog(program)}`);
  return program;
}

// The tablet page: state, the I/O loop and the view, wired together. Every
// action goes through `reduce`; the page is redrawn once per frame at most.

import { PhotoLayer } from "./gl";
import { listen } from "./input";
import { Link } from "./link";
import { type Action, initial, reduce, type Size } from "./state";
import { dom, render } from "./view";

const layer = PhotoLayer.create(document.getElementById("photo-layer") as HTMLCanvasElement);
const d = dom(layer);
const stage = document.getElementById("stage") as HTMLElement;
const file = document.getElementById("file") as HTMLInputElement;

const box = (): Size => ({ width: stage.clientWidth, height: stage.clientHeight });
let state = initial(box(), window.devicePixelRatio || 1, layer?.maxTexture ?? 0);
let drawn = false;

const link = new Link(dispatch);

function dispatch(action: Action): void {
  const [next, effects] = reduce(state, action);
  if (next !== state && drawn) {
    drawn = false;
    requestAnimationFrame(() => {
      drawn = true;
      render(state, d);
    });
  }
  state = next;
  for (const effect of effects) link.perform(effect);
}

listen(d, () => (state.photo ? state.camera : null), dispatch, file);
new ResizeObserver(() => dispatch({ kind: "resize", box: box(), dpr: window.devicePixelRatio || 1 })).observe(stage);
render(state, d);
drawn = true;
dispatch({ kind: "pickPhoto", file: null });

// `npm run build`: bundles src/ into dist/ (app.js, app.css, index.html),
// which caricd embeds; the same sources give the same bytes.
import { copyFile, mkdir } from "node:fs/promises";
import { build } from "esbuild";

await mkdir("dist", { recursive: true });
await build({
  entryPoints: ["src/main.ts"],
  bundle: true,
  format: "iife",
  target: "es2022",
  minify: true,
  legalComments: "none",
  outfile: "dist/app.js",
  logLevel: "warning",
});
await copyFile("src/app.css", "dist/app.css");
await copyFile("src/index.html", "dist/index.html");

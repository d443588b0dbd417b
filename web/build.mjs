// Builds the 3-D view's bundle from web/src into gcs/web/static (package data of gcs.web, so a
// wheel carries it): one bundle (three.js included) plus the page and its CSS. Writes into a
// staging folder and renames it into place, so the bundle is never half-written.
import { build } from "esbuild";
import { copyFileSync, mkdirSync, rmSync, renameSync, statSync, writeFileSync, existsSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const dist = join(here, "..", "gcs", "web", "static");
const stage = join(here, "..", "gcs", "web", "static.part");
const t0 = performance.now();
rmSync(stage, { recursive: true, force: true });
mkdirSync(stage, { recursive: true });
await build({
  entryPoints: [join(here, "src", "main.js")],
  bundle: true,
  minify: true,
  format: "iife",
  target: ["es2020"],
  outfile: join(stage, "app.js"),
  legalComments: "linked",
  logLevel: "warning",
});
for (const f of ["index.html", "app.css"]) copyFileSync(join(here, "src", f), join(stage, f));
const bytes = statSync(join(stage, "app.js")).size;
const ms = Math.round(performance.now() - t0);
writeFileSync(join(stage, "build.json"), JSON.stringify({ app_js_bytes: bytes, build_ms: ms }) + "\n");
rmSync(dist, { recursive: true, force: true });
renameSync(stage, dist);
console.log(`gcs/web/static: app.js ${(bytes / 1024).toFixed(0)} KiB, built in ${ms} ms`);
if (!existsSync(join(dist, "index.html"))) process.exit(1);

// Bundles the app (and Leaflet, from node_modules) into tdl_web/static: nothing is fetched at run time.
import { build } from "esbuild";
import { copyFileSync, mkdirSync } from "node:fs";

const out = new URL("../tdl_web/static/", import.meta.url).pathname;
mkdirSync(out, { recursive: true });
await build({
  entryPoints: { app: "src/main.js" },
  bundle: true, minify: true, sourcemap: true, target: "es2020",
  loader: { ".png": "dataurl", ".svg": "dataurl" },
  outdir: out, logLevel: "warning",
});
copyFileSync("index.html", out + "index.html");
console.log(`web app bundled into ${out}`);

// Reads an OME-Zarr store written by microvol with the npm reader @fideus-labs/ngff-zarr (its
// schema validation on) and prints what a test compares with the volume written:
//   {"image": {"levels", "shape", "scale", "translation"}, "omero": [channel labels],
//    "labels": {NAME: {"levels", "shape", "nonzero" (level 0), "colors": [label values]}}}
// Exit status 1, with the reason on stderr, when the reader or a schema rejects the store.
import fs from "node:fs";
import path from "node:path";
import { fromNgffZarr } from "@fideus-labs/ngff-zarr";
import * as zarr from "zarrita";
import { LabelSchemaV04, OmeroSchema } from "./node_modules/@fideus-labs/ngff-zarr/esm/schemas/ome_zarr.js";

const attrsOf = (dir) => JSON.parse(fs.readFileSync(path.join(dir, ".zattrs"), "utf8"));

async function describe(dir) {
  const multiscales = await fromNgffZarr(dir, { validate: true });
  const first = multiscales.images[0];
  return { multiscales, first, levels: multiscales.images.length, shape: first.data.shape };
}

async function main(store) {
  const image = await describe(store);
  const root = attrsOf(store);
  const omero = OmeroSchema.parse(root.omero);
  const out = {
    image: {
      levels: image.levels,
      shape: image.shape,
      scale: image.first.scale,
      translation: image.first.translation,
    },
    omero: omero.channels.map((c) => c.label),
    labels: {},
  };
  const labelsDir = path.join(store, "labels");
  if (fs.existsSync(path.join(labelsDir, ".zattrs"))) {
    for (const name of attrsOf(labelsDir).labels) {
      const dir = path.join(labelsDir, name);
      const label = await describe(dir);
      const metadata = LabelSchemaV04.parse(attrsOf(dir))["image-label"];
      // zarrita decodes the chunks (the package's own zarrGet needs Web Workers).
      const data = await zarr.get(label.first.data);
      let nonzero = 0;
      for (const v of data.data) nonzero += v !== 0 ? 1 : 0;
      out.labels[name] = {
        levels: label.levels,
        shape: label.shape,
        nonzero,
        source: metadata.source?.image ?? null,
        colors: (metadata.colors ?? []).map((c) => c["label-value"]),
      };
    }
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

main(process.argv[2]).then(
  () => process.exit(0),
  (error) => {
    process.stderr.write(`ngff check: ${error.stack ?? error}\n`);
    process.exit(1);
  },
);

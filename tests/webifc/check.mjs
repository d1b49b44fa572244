// Independent reader check: open IFC files with web-ifc (That Open Company's C++/WASM engine)
// and print, as one JSON object per file on stdout, the number of walls, doors, windows, spaces
// (and slabs, coverings, openings) and, per element, whether web-ifc produced geometry for it,
// its triangle count and its mesh volume (m^3, from the placed triangles).
//
// usage: node check.mjs FILE.ifc [FILE.ifc ...]
import { readFileSync } from "node:fs";
import * as WebIFC from "web-ifc";

const TYPES = {
  IfcWall: WebIFC.IFCWALL,
  IfcWallStandardCase: WebIFC.IFCWALLSTANDARDCASE,
  IfcDoor: WebIFC.IFCDOOR,
  IfcWindow: WebIFC.IFCWINDOW,
  IfcSpace: WebIFC.IFCSPACE,
  IfcSlab: WebIFC.IFCSLAB,
  IfcCovering: WebIFC.IFCCOVERING,
  IfcStairFlight: WebIFC.IFCSTAIRFLIGHT,
  IfcOpeningElement: WebIFC.IFCOPENINGELEMENT,
};

function transform(m, x, y, z) {
  // column-major 4x4
  return [
    m[0] * x + m[4] * y + m[8] * z + m[12],
    m[1] * x + m[5] * y + m[9] * z + m[13],
    m[2] * x + m[6] * y + m[10] * z + m[14],
  ];
}

function elementGeometry(api, modelID, expressID) {
  const flat = api.GetFlatMesh(modelID, expressID);
  let triangles = 0;
  let vertices = 0;
  let volume = 0;
  for (let g = 0; g < flat.geometries.size(); g++) {
    const placed = flat.geometries.get(g);
    const geom = api.GetGeometry(modelID, placed.geometryExpressID);
    const verts = api.GetVertexArray(geom.GetVertexData(), geom.GetVertexDataSize());
    const index = api.GetIndexArray(geom.GetIndexData(), geom.GetIndexDataSize());
    const m = placed.flatTransformation;
    vertices += verts.length / 6;
    triangles += index.length / 3;
    for (let t = 0; t < index.length; t += 3) {
      const p = [0, 1, 2].map((k) => {
        const i = index[t + k] * 6;
        return transform(m, verts[i], verts[i + 1], verts[i + 2]);
      });
      const [a, b, c] = p;
      volume +=
        (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
    }
    if (typeof geom.delete === "function") geom.delete();
  }
  if (typeof flat.delete === "function") flat.delete();
  return { vertices, triangles, volume };
}

const api = new WebIFC.IfcAPI();
await api.Init();
for (const file of process.argv.slice(2)) {
  const out = { file, schema: null, counts: {}, elements: {} };
  try {
    const modelID = api.OpenModel(new Uint8Array(readFileSync(file)));
    out.schema = api.GetModelSchema(modelID);
    for (const [name, type] of Object.entries(TYPES)) {
      const ids = api.GetLineIDsWithType(modelID, type, false);
      out.counts[name] = ids.size();
      out.elements[name] = [];
      for (let i = 0; i < ids.size(); i++) {
        const id = ids.get(i);
        const line = api.GetLine(modelID, id);
        const g = elementGeometry(api, modelID, id);
        out.elements[name].push({
          id,
          name: line.Name ? line.Name.value : null,
          has_geometry: g.triangles > 0,
          triangles: g.triangles,
          volume: g.volume,
        });
      }
    }
    api.CloseModel(modelID);
  } catch (err) {
    out.error = String(err && err.stack ? err.stack : err);
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

// Foxglove's own JSON-schema parser (Foxglove Studio 1.48's parseJsonSchema, the same logic as
// Lichtblick's) and ajv, over every channel of a recording or a live view.
//   node foxglove_schemas.js CHANNELS.json
// CHANNELS.json: {topic: {"name": schema name, "schema": JSON Schema, "messages": [JSON, ...]}}.
// Prints one JSON line per topic and exits 1 if any schema is refused or any message invalid.
// The parser is taken from the published npm bundle at run time (it is not exported on its own).
const fs = require("fs");
const path = require("path");
const Ajv2020 = require("ajv/dist/2020").default;

function loadParser() {
  const bundle = fs.readFileSync(
    path.join(__dirname, "node_modules/@foxglove/studio-base/assets/index.js"), "utf8");
  const start = bundle.indexOf(";// CONCATENATED MODULE: ../mcap-support/src/parseJsonSchema.ts");
  const end = bundle.indexOf("// EXTERNAL MODULE", start);
  if (start < 0 || end < 0) throw new Error("parseJsonSchema not found in @foxglove/studio-base");
  const source = 'const base64 = require("@protobufjs/base64");\n' + bundle.slice(start, end) +
    "\nmodule.exports = { parseJsonSchema };\n";
  const file = path.join(__dirname, "node_modules/.parseJsonSchema.js");
  fs.writeFileSync(file, source);
  return require(file).parseJsonSchema;
}

if (require.main !== module) {
  loadParser();
  module.exports = { loadParser };
  return;
}
const parseJsonSchema = loadParser();
const channels = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
const ajv = new Ajv2020({ strict: true, strictTuples: false, allErrors: false });
let failed = 0;
for (const [topic, ch] of Object.entries(channels)) {
  const out = { topic, name: ch.name, parsed: false, messages: 0, invalid: 0 };
  try {
    const { datatypes } = parseJsonSchema(ch.schema, ch.name);
    out.parsed = true;
    out.datatypes = datatypes.size;
  } catch (e) {
    out.error = e.message;
  }
  try {
    const validate = ajv.compile(ch.schema);
    for (const m of ch.messages || []) {
      out.messages++;
      if (!validate(m)) {
        out.invalid++;
        out.firstInvalid = out.firstInvalid || ajv.errorsText(validate.errors);
      }
    }
  } catch (e) {
    out.ajvError = e.message;
  }
  if (!out.parsed || out.invalid || out.ajvError) failed++;
  console.log(JSON.stringify(out));
}
process.exit(failed ? 1 : 0);

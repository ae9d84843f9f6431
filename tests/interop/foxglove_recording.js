// A myolink recording read the way Foxglove reads it: @mcap/core's streaming reader (CRCs on),
// JSON channels through Foxglove's JSON-schema parser and ajv, protobuf channels decoded with
// protobufjs from the schema's own FileDescriptorSet (as Studio's parseChannel does).
//   node foxglove_recording.js FILE.mcap [TF_TOPIC_SUFFIX]
// Prints one JSON object: per topic its schema, encoding, message count, parse/validation result;
// and every 10th decoded FrameTransforms message on the topic ending in TF_TOPIC_SUFFIX.
const fs = require("fs");
const path = require("path");
const { McapStreamReader } = require("@mcap/core");
const { decompress } = require("fzstd");
const protobufjs = require("protobufjs");
const { FileDescriptorSet } = require("protobufjs/ext/descriptor");
const Ajv2020 = require("ajv/dist/2020").default;

require("./foxglove_schemas.js").loadParser;  // writes node_modules/.parseJsonSchema.js
const { parseJsonSchema } = require(path.join(__dirname, "node_modules/.parseJsonSchema.js"));
const [file, tfSuffix = "/view/tf"] = process.argv.slice(2);
const reader = new McapStreamReader({ validateCrcs: true, decompressHandlers: { zstd: (b) => decompress(b) } });
reader.append(fs.readFileSync(file));
const ajv = new Ajv2020({ strict: true, strictTuples: false });
const schemas = new Map(), channels = new Map(), topics = {}, tf = [];
let tfSeen = 0;
for (let rec; (rec = reader.nextRecord()); ) {
  if (rec.type === "Schema") schemas.set(rec.id, rec);
  else if (rec.type === "Channel") {
    if (channels.has(rec.id)) continue;  // repeated in every chunk
    const sch = schemas.get(rec.schemaId);
    const t = topics[rec.topic] = { schema: sch.name, encoding: rec.messageEncoding, schemaEncoding: sch.encoding,
                                    messages: 0, invalid: 0, parsed: false };
    try {
      if (sch.encoding === "jsonschema") {
        const schema = JSON.parse(new TextDecoder().decode(sch.data));
        parseJsonSchema(schema, sch.name);
        channels.set(rec.id, { topic: rec.topic, validate: ajv.compile(schema) });
      } else if (sch.encoding === "protobuf") {
        const root = protobufjs.Root.fromDescriptor(FileDescriptorSet.decode(sch.data));
        root.resolveAll();
        channels.set(rec.id, { topic: rec.topic, type: root.lookupType(sch.name) });
      }
      t.parsed = true;
    } catch (e) { t.error = e.message; channels.set(rec.id, { topic: rec.topic }); }
  } else if (rec.type === "Message") {
    const ch = channels.get(rec.channelId), t = topics[ch.topic];
    t.messages++;
    try {
      if (ch.validate) {
        if (t.messages <= 200 && !ch.validate(JSON.parse(new TextDecoder().decode(rec.data)))) {
          t.invalid++; t.firstInvalid = t.firstInvalid || ajv.errorsText(ch.validate.errors);
        }
      } else if (ch.type) {
        const msg = ch.type.toObject(ch.type.decode(rec.data), { defaults: true, longs: String });
        if (ch.topic.endsWith(tfSuffix) && tfSeen++ % 10 === 0) {
          tf.push({ log_time: rec.logTime.toString(), transforms: msg.transforms.map(
            (x) => [x.child_frame_id ?? x.childFrameId, x.translation.x, x.translation.y, x.translation.z]) });
        }
      }
    } catch (e) { t.invalid++; t.firstInvalid = t.firstInvalid || e.message; }
  }
}
console.log(JSON.stringify({ topics, tf }));

// @foxglove/ws-protocol's own client against a live view: node foxglove_client.js URL SUBPROTOCOL SECONDS
// Subscribes to every advertised channel and prints one JSON object: the server's name, each
// channel's schema (and whether Foxglove's JSON-schema parser takes it), messages per topic,
// the first and last log time per topic, and the last JSON message per topic.
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const path = require("path");

const [url, subprotocol, seconds] = process.argv.slice(2);
require("./foxglove_schemas.js");  // extracts Foxglove's parser into node_modules/.parseJsonSchema.js
const { parseJsonSchema: parse } = require(path.join(__dirname, "node_modules/.parseJsonSchema.js"));
const out = { subprotocol, server: null, channels: {}, counts: {}, first_ns: {}, last_ns: {}, last: {}, errors: [] };
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const topicOf = new Map();
client.on("error", (e) => out.errors.push(String(e && e.message ? e.message : e)));
client.on("serverInfo", (info) => { out.server = info.name; out.negotiated = ws.protocol; });
client.on("advertise", (channels) => {
  for (const ch of channels) {
    const entry = { name: ch.schemaName, encoding: ch.encoding, schemaEncoding: ch.schemaEncoding };
    if (ch.schemaEncoding === "jsonschema") {
      try { parse(JSON.parse(ch.schema), ch.schemaName); entry.parsed = true; }
      catch (e) { entry.parsed = false; entry.error = e.message; }
    }
    out.channels[ch.topic] = entry;
    topicOf.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const topic = topicOf.get(subscriptionId);
  out.counts[topic] = (out.counts[topic] || 0) + 1;
  const t = timestamp.toString();
  if (!(topic in out.first_ns)) out.first_ns[topic] = t;
  out.last_ns[topic] = t;
  if (out.channels[topic] && out.channels[topic].encoding === "json") {
    out.last[topic] = JSON.parse(new TextDecoder().decode(data));
  }
});
ws.on("unexpected-response", (_req, res) => { out.errors.push(`HTTP ${res.statusCode}`); });
setTimeout(() => { console.log(JSON.stringify(out)); client.close(); process.exit(0); }, Number(seconds) * 1000);

// A Foxglove WebSocket client (the protocol's own library, @foxglove/ws-protocol) that
// subscribes to the given topics, decodes each message with the channel's ros2msg schema
// (@foxglove/rosmsg, @foxglove/rosmsg2-serialization: what Foxglove itself uses) and
// prints one JSON object: per topic the schema name and the first decoded messages.
//   node --experimental-websocket foxglove_client.mjs ws://127.0.0.1:PORT TIMEOUT_S /a /b
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = serialization;

const [url, timeoutText, ...topics] = process.argv.slice(2);
const want = new Set(topics);
const keep = 3;
const out = { topics: {}, channels: [] };
const readers = new Map();   // subscription id -> { topic, reader }
// foxglove-sdk servers speak the protocol as "foxglove.sdk.v1" (the same messages as
// the library's "foxglove.websocket.v1"); offer both
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });

function done(code) {
  process.stdout.write(JSON.stringify(out, (k, v) => (typeof v === "bigint" ? Number(v)
    : ArrayBuffer.isView(v) ? Array.from(v, (x) => (typeof x === "bigint" ? Number(x) : x)) : v)) + "\n");
  try { client.close(); } catch (e) { /* closing anyway */ }
  process.exit(code);
}

client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels.push(ch.topic);
    if (!want.has(ch.topic) || [...readers.values()].some((r) => r.topic === ch.topic)) continue;
    const defs = parse(ch.schema, { ros2: true });
    const id = client.subscribe(ch.id);
    readers.set(id, { topic: ch.topic, reader: new MessageReader(defs), schema: ch.schemaName,
                      encoding: ch.encoding });
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const r = readers.get(subscriptionId);
  if (!r) return;
  const t = (out.topics[r.topic] ??= { schema: r.schema, encoding: r.encoding, count: 0, messages: [] });
  t.count += 1;
  if (t.messages.length < keep) {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    t.messages.push(r.reader.readMessage(bytes));
  }
  // a latched topic (/tf_static) may carry one message only: one of each is enough
  if ([...want].every((w) => (out.topics[w]?.count ?? 0) >= 1)) done(0);
});
client.on("error", (e) => { out.error = String(e?.message ?? e); });
setTimeout(() => done(1), Number(timeoutText) * 1000);

// An independent Foxglove WebSocket client for tests/it/live_view.rs: the protocol client of the
// npm package @foxglove/ws-protocol over the `ws` package, payloads validated with ajv against
// the JSON schemas the server advertises. Nothing of precess is used here.
//
//   node client.mjs full URL TOPICS COLLECT_S   advertisements, subscribe to everything,
//                                               validate and count for COLLECT_S seconds,
//                                               try to publish and to set a parameter,
//                                               unsubscribe, reconnect
//   node client.mjs stall URL SECONDS           subscribe to everything, then stop reading
//                                               the socket for SECONDS (a stalled client)
//   node client.mjs watch URL SECONDS           (benches/live_view.sh) wait up to 10 s for
//                                               the server, subscribe to everything, read
//                                               until the server goes or SECONDS pass
//
// TOPICS: comma-separated topics that must be advertised; the first is the one subscribed to
// after reconnecting. Prints one JSON object on stdout.

import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";
import Ajv2020 from "ajv/dist/2020.js";

const { FoxgloveClient } = wsProtocol;
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const decoder = new TextDecoder();

function fail(message) {
  console.log(JSON.stringify({ error: message }));
  process.exit(1);
}

/** Where a schema still refers elsewhere ($ref, $defs, definitions), or null. */
function firstReference(value, at = "") {
  if (Array.isArray(value)) {
    for (let i = 0; i < value.length; i++) {
      const r = firstReference(value[i], `${at}/${i}`);
      if (r) return r;
    }
  } else if (value && typeof value === "object") {
    for (const [k, v] of Object.entries(value)) {
      if (k === "$ref" || k === "$defs" || k === "definitions") return `${at}/${k}`;
      const r = firstReference(v, `${at}/${k}`);
      if (r) return r;
    }
  }
  return null;
}

// The protocol's subprotocol: `foxglove.sdk.v1` is the name the foxglove SDK's server (and
// the current Foxglove app, Lichtblick since its PR #819) uses for what @foxglove/ws-protocol
// calls `foxglove.websocket.v1` (FoxgloveClient.SUPPORTED_SUBPROTOCOL): the same protocol.
// Both are offered; the server picks the one it speaks.
const SUBPROTOCOLS = ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];

/** Whether the server accepts a client offering only `protocols` (the handshake). */
function accepts(url, protocols) {
  return new Promise((resolve) => {
    const ws = new WebSocket(url, protocols);
    ws.on("open", () => {
      ws.close();
      resolve({ accepted: true, status: 101 });
    });
    ws.on("unexpected-response", (_req, res) => resolve({ accepted: false, status: res.statusCode }));
    ws.on("error", (e) => resolve({ accepted: false, status: String(e) }));
  });
}

/** Connects with the protocol's subprotocol; resolves once the socket is open. */
function connect(url) {
  const ws = new WebSocket(url, SUBPROTOCOLS);
  const client = new FoxgloveClient({ ws });
  const state = { ws, client, channels: new Map(), serverInfo: null, statuses: [] };
  client.on("serverInfo", (info) => (state.serverInfo = info));
  client.on("advertise", (chs) => chs.forEach((c) => state.channels.set(c.id, c)));
  client.on("unadvertise", (ids) => ids.forEach((id) => state.channels.delete(id)));
  client.on("status", (s) => state.statuses.push(s));
  client.on("error", (e) => state.statuses.push({ level: -1, message: String(e) }));
  return new Promise((resolve, reject) => {
    client.on("open", () => resolve(state));
    ws.on("error", (e) => reject(new Error(`connecting to ${url}: ${e}`)));
    setTimeout(() => reject(new Error(`no connection to ${url} within 10 s`)), 10000);
  });
}

/** [`connect`], retried for up to 5 s while the server is not listening yet. */
async function connectRetrying(url, what) {
  const end = Date.now() + 5000;
  for (;;) {
    try {
      return await connect(url);
    } catch (e) {
      if (Date.now() > end) fail(`${what}: ${e}`);
      await sleep(200);
    }
  }
}

async function waitFor(pred, ms, what) {
  const end = Date.now() + ms;
  while (!pred()) {
    if (Date.now() > end) fail(`timed out waiting for ${what}`);
    await sleep(20);
  }
}

function topicsOf(state) {
  return [...state.channels.values()].map((c) => c.topic);
}

async function full(url, wanted, collectS) {
  const s = await connectRetrying(url, "first connection");
  await waitFor(() => s.serverInfo !== null, 5000, "serverInfo");
  await waitFor(
    () => wanted.every((t) => topicsOf(s).includes(t)),
    10000,
    `advertisements of ${wanted.join(", ")}`,
  );
  const protocol = s.ws.protocol;
  const ajv = new Ajv2020({ strict: false, validateFormats: false });
  const topics = {};
  const bySub = new Map();
  for (const ch of s.channels.values()) {
    const t = {
      schema_name: ch.schemaName,
      encoding: ch.encoding,
      schema_encoding: ch.schemaEncoding ?? null,
      schema: ch.schema,
      reference: null,
      compile_error: null,
      count: 0,
      invalid: 0,
      first_invalid: null,
      first_s: null,
      last_s: null,
    };
    let validate = null;
    try {
      const schema = JSON.parse(ch.schema);
      t.reference = firstReference(schema);
      validate = ajv.compile(schema);
    } catch (e) {
      t.compile_error = String(e);
    }
    topics[ch.topic] = t;
    const sub = s.client.subscribe(ch.id);
    bySub.set(sub, { t, validate });
  }
  let afterUnsubscribe = 0;
  let unsubscribed = false;
  const start = Date.now();
  s.client.on("message", ({ subscriptionId, data }) => {
    if (unsubscribed) {
      afterUnsubscribe++;
      return;
    }
    const entry = bySub.get(subscriptionId);
    if (!entry) return;
    const { t, validate } = entry;
    const now = (Date.now() - start) / 1000;
    t.count++;
    t.first_s ??= now;
    t.last_s = now;
    let msg;
    try {
      msg = JSON.parse(decoder.decode(data));
    } catch (e) {
      t.invalid++;
      t.first_invalid ??= `not JSON: ${e}`;
      return;
    }
    if (validate && !validate(msg)) {
      t.invalid++;
      t.first_invalid ??= JSON.stringify(validate.errors).slice(0, 400);
    }
  });
  // Another client connecting and leaving: the server logs it, so /log has lines to check.
  await sleep(500);
  (await connectRetrying(url, "second client")).client.close();
  await sleep(collectS * 1000);

  // Publishing, and a parameter write: both must be refused (read-only server).
  const before = s.statuses.length;
  s.client.advertise({ topic: "/precess/publish_attempt", encoding: "json", schemaName: "x" });
  s.client.setParameters([{ name: "/precess/param_attempt", value: 1 }], "attempt");
  await waitFor(() => s.statuses.length >= before + 2, 3000, "status answers to publish/set");
  const refusals = s.statuses.slice(before).map((st) => ({ level: st.level, message: st.message }));

  // Unsubscribe: nothing more arrives (after what was already in flight).
  for (const sub of bySub.keys()) s.client.unsubscribe(sub);
  await sleep(500);
  unsubscribed = true;
  await sleep(1500);
  s.client.close();

  // Reconnect: advertisements again, one subscription, messages again.
  const r = await connectRetrying(url, "reconnection");
  await waitFor(() => topicsOf(r).includes(wanted[0]), 5000, "re-advertisement");
  const ch = [...r.channels.values()].find((c) => c.topic === wanted[0]);
  let reconnectMessages = 0;
  r.client.on("message", () => reconnectMessages++);
  r.client.subscribe(ch.id);
  await waitFor(() => reconnectMessages >= 3, 5000, "messages after reconnecting");
  r.client.close();

  const span = (t) => (t.count > 1 ? t.last_s - t.first_s : 0);
  for (const t of Object.values(topics)) t.rate_hz = span(t) > 0 ? (t.count - 1) / span(t) : 0;
  const legacyOnly = await accepts(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  return {
    subprotocol: protocol,
    offered: SUBPROTOCOLS,
    legacy_name_only: legacyOnly,
    server_name: s.serverInfo.name,
    capabilities: s.serverInfo.capabilities,
    topics,
    refusals,
    after_unsubscribe: afterUnsubscribe,
    reconnect_messages: reconnectMessages,
  };
}

async function stall(url, seconds) {
  const s = await connectRetrying(url, "connection");
  await waitFor(() => topicsOf(s).includes("/loop/timing"), 10000, "advertisements");
  let received = 0;
  s.client.on("message", () => received++);
  for (const ch of s.channels.values()) s.client.subscribe(ch.id);
  await waitFor(() => received > 0, 5000, "a first message");
  // Stop reading: the kernel buffers fill, then the server's outbox for this client.
  s.ws._socket.pause();
  const pausedAt = received;
  await sleep(seconds * 1000);
  return { received_before_pause: pausedAt };
}

async function watch(url, seconds) {
  const end = Date.now() + 10000;
  let s;
  for (;;) {
    try {
      s = await connect(url);
      break;
    } catch (e) {
      if (Date.now() > end) fail(`watch: ${e}`);
      await sleep(20);
    }
  }
  let received = 0;
  const subscribed = new Set();
  const subscribeAll = () => {
    for (const ch of s.channels.values()) {
      if (!subscribed.has(ch.id)) {
        subscribed.add(ch.id);
        s.client.subscribe(ch.id);
      }
    }
  };
  s.client.on("advertise", subscribeAll);
  s.client.on("message", () => received++);
  subscribeAll();
  let closed = false;
  s.client.on("close", () => (closed = true));
  const stop = Date.now() + seconds * 1000;
  while (!closed && Date.now() < stop) await sleep(50);
  return { received, channels: subscribed.size };
}

const [mode, url, ...rest] = process.argv.slice(2);
try {
  let out;
  if (mode === "full") {
    out = await full(url, rest[0].split(",").filter(Boolean), Number(rest[1]));
  } else if (mode === "watch") {
    out = await watch(url, Number(rest[0]));
  } else if (mode === "stall") {
    out = await stall(url, Number(rest[0]));
  } else {
    fail(`unknown mode ${mode}`);
  }
  console.log(JSON.stringify(out));
  process.exit(0);
} catch (e) {
  fail(String(e && e.stack ? e.stack : e));
}

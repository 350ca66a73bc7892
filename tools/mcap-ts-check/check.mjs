// Reads a strut-kf MCAP file with @mcap/core, the TypeScript reader Foxglove uses, twice:
// streaming (every record, CRCs validated) and indexed (summary + chunk/message indexes, as
// Foxglove opens a local file). Every message is JSON.parse'd; its "timestamp" must equal its
// log_time. Messages whose schema is one of Foxglove's (`foxglove.<Name>`) are validated
// against that schema of @foxglove/schemas (with ajv), and the schema stored in the file must
// be the package's; their time is the first transform's or entity's timestamp when the
// message has no top-level one (FrameTransforms, SceneUpdate). Prints a JSON summary on
// stdout; exits 1 on any problem.
//
//   node tools/mcap-ts-check/check.mjs FILE.mcap
import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import lz4 from "lz4js";
import Ajv from "ajv";
import { createRequire } from "node:module";
const foxgloveSchemas = createRequire(import.meta.url)("@foxglove/schemas/jsonschema");

const ajv = new Ajv({ strict: false, allErrors: true });
const validators = new Map();
let foxgloveMessages = 0;

function isDeepStrictEqual(a, b) {
  return JSON.stringify(sortKeys(a)) === JSON.stringify(sortKeys(b));
}
function sortKeys(v) {
  if (Array.isArray(v)) return v.map(sortKeys);
  if (v && typeof v === "object") return Object.fromEntries(Object.keys(v).sort().map((k) => [k, sortKeys(v[k])]));
  return v;
}

// The validator of a `foxglove.<Name>` schema (null for other schemas); the stored schema must
// be @foxglove/schemas' own.
function foxgloveValidator(schema) {
  if (!schema || !schema.name.startsWith("foxglove.")) return null;
  if (validators.has(schema.id)) return validators.get(schema.id);
  const name = schema.name.slice("foxglove.".length);
  const official = foxgloveSchemas[name];
  if (!official) fail(`schema ${schema.name}: not in @foxglove/schemas`);
  const stored = JSON.parse(new TextDecoder().decode(schema.data));
  if (!isDeepStrictEqual(stored, official)) fail(`schema ${schema.name}: differs from @foxglove/schemas`);
  const v = ajv.compile(official);
  validators.set(schema.id, v);
  return v;
}

const decompressHandlers = {
  zstd: (buffer, decompressedSize) => {
    const out = zstdDecompress(buffer, new Uint8Array(Number(decompressedSize)));
    return out;
  },
  lz4: (buffer, decompressedSize) => {
    const out = new Uint8Array(Number(decompressedSize));
    const n = lz4.decompressFrame(buffer, out);
    return out.subarray(0, n);
  },
};

function fail(msg) {
  process.stderr.write(`mcap-ts-check: ${msg}\n`);
  process.exit(1);
}

function checkMessage(where, channel, schema, msg) {
  let body;
  try {
    body = JSON.parse(new TextDecoder("utf-8", { fatal: true }).decode(msg.data));
  } catch (e) {
    fail(`${where}: ${channel.topic} sequence ${msg.sequence}: not JSON: ${e}`);
  }
  if (channel.messageEncoding !== "json") fail(`${channel.topic}: message encoding ${channel.messageEncoding}`);
  if (schema && schema.encoding !== "jsonschema") fail(`${channel.topic}: schema encoding ${schema.encoding}`);
  const validate = foxgloveValidator(schema);
  if (validate) {
    if (!validate(body)) fail(`${where}: ${channel.topic} sequence ${msg.sequence}: not a valid ${schema.name}: ${ajv.errorsText(validate.errors)}`);
    if (where === "stream") foxgloveMessages += 1;
  }
  const ts = body.timestamp ?? body.transforms?.[0]?.timestamp ?? body.entities?.[0]?.timestamp;
  if (!ts || typeof ts.sec !== "number" || typeof ts.nsec !== "number") {
    fail(`${where}: ${channel.topic} sequence ${msg.sequence}: no {sec, nsec} timestamp`);
  }
  const ns = BigInt(ts.sec) * 1000000000n + BigInt(ts.nsec);
  if (ns !== msg.logTime) fail(`${where}: ${channel.topic} sequence ${msg.sequence}: timestamp ${ns} != logTime ${msg.logTime}`);
  return body;
}

async function main() {
  const file = process.argv[2];
  if (!file) fail("usage: node check.mjs FILE.mcap");
  const bytes = await readFile(file);

  // 1. Streaming, every record, CRCs validated.
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(bytes);
  const schemas = new Map();
  const channels = new Map();
  const topics = {};
  const metadata = {};
  const invalid = {};
  let messages = 0;
  let footer = false;
  for (let rec; (rec = stream.nextRecord()); ) {
    switch (rec.type) {
      case "Schema":
        schemas.set(rec.id, rec);
        break;
      case "Channel":
        channels.set(rec.id, rec);
        break;
      case "Metadata":
        metadata[rec.name] = Object.fromEntries(rec.metadata);
        break;
      case "Message": {
        const ch = channels.get(rec.channelId);
        if (!ch) fail(`message on unknown channel ${rec.channelId}`);
        const body = checkMessage("stream", ch, schemas.get(ch.schemaId), rec);
        messages += 1;
        topics[ch.topic] = (topics[ch.topic] ?? 0) + 1;
        const bad = Array.isArray(body.valid) ? body.valid.filter((v) => !v).length : body.valid === false ? 1 : 0;
        invalid[ch.topic] = (invalid[ch.topic] ?? 0) + bad;
        break;
      }
      case "Footer":
        footer = true;
        break;
      default:
        break;
    }
  }
  if (!stream.done() || !footer) fail(`stream reader did not reach the end (${stream.bytesRemaining()} bytes left)`);

  // 2. Indexed, as Foxglove opens a file: summary, chunk indexes, message indexes.
  const handle = await open(file, "r");
  const readable = {
    size: async () => BigInt((await handle.stat()).size),
    read: async (offset, size) => {
      const buf = new Uint8Array(Number(size));
      await handle.read(buf, 0, Number(size), Number(offset));
      return buf;
    },
  };
  const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  let indexedMessages = 0;
  let last = -1n;
  for await (const msg of indexed.readMessages()) {
    const ch = indexed.channelsById.get(msg.channelId);
    checkMessage("indexed", ch, indexed.schemasById.get(ch.schemaId), msg);
    if (msg.logTime < last) fail(`indexed reader: log time went back at ${ch.topic} ${msg.sequence}`);
    last = msg.logTime;
    indexedMessages += 1;
  }
  await handle.close();
  if (indexedMessages !== messages) fail(`indexed reader saw ${indexedMessages} messages, stream reader ${messages}`);
  const schemaOf = {};
  for (const ch of channels.values()) schemaOf[ch.topic] = schemas.get(ch.schemaId)?.name ?? "";
  const channelMetadata = {};
  for (const ch of channels.values()) channelMetadata[ch.topic] = Object.fromEntries(ch.metadata);
  process.stdout.write(
    JSON.stringify({ messages, indexed_messages: indexedMessages, foxglove_messages: foxgloveMessages, topics, schemas: schemaOf, invalid, metadata, channel_metadata: channelMetadata }) + "\n",
  );
}

main().catch((e) => fail(e?.stack ?? String(e)));

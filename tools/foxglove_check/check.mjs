// Checks an sm-drake MCAP log with Foxglove's own TypeScript packages, independently of the Python code:
// @mcap/core reads it (every chunk's CRC), protobufjs decodes every message by the schema the log
// carries, and ajv validates every message of a foxglove.* schema against the JSON schema
// @foxglove/schemas publishes for it. sm_drake.* messages must decode to numbers (and arrays of them)
// of one length per field, and their `timestamp` (a google.protobuf.Timestamp), when they have one, to
// their log time; a JSON channel's messages must satisfy the JSON schema the log gives it. Prints one
// JSON line: per topic, the messages checked; exits 1 on the first invalid message, naming it.
//
//     node check.mjs LOG
import { readFile } from "node:fs/promises";
import { createRequire } from "node:module";

import { McapIndexedReader } from "@mcap/core";
import Ajv from "ajv";
import { decompress } from "fzstd";
import protobuf from "protobufjs";

const require = createRequire(import.meta.url);
const descriptor = require("protobufjs/ext/descriptor");
const jsonSchemas = require("@foxglove/schemas/jsonschema");

const fail = (text) => {
  console.error(`foxglove check: ${text}`);
  process.exit(1);
};

const bytes = await readFile(process.argv[2]);
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});

// protobuf's Timestamp and Duration are {sec, nsec} in the JSON form Foxglove's schemas describe.
const jsonForm = (value) => {
  if (Array.isArray(value)) return value.map(jsonForm);
  if (value !== null && typeof value === "object") {
    const keys = Object.keys(value);
    if (keys.length === 2 && keys.includes("seconds") && keys.includes("nanos")) {
      return { sec: value.seconds, nsec: value.nanos };
    }
    return Object.fromEntries(keys.map((key) => [key, jsonForm(value[key])]));
  }
  return value;
};

const ajv = new Ajv({ strict: false, allErrors: false });
const types = new Map();
const checks = new Map();
const jsonChannels = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  if (schema !== undefined && schema.encoding === "jsonschema") {
    jsonChannels.set(id, ajv.compile(JSON.parse(new TextDecoder().decode(schema.data))));
    continue;
  }
  if (schema === undefined || schema.encoding !== "protobuf") continue;
  const set = descriptor.FileDescriptorSet.decode(schema.data);
  const root = protobuf.Root.fromDescriptor(set, { keepCase: true }); // the fields as the .proto names them
  types.set(id, root.lookupType(schema.name));
  if (schema.name.startsWith("foxglove.")) {
    const published = jsonSchemas[schema.name.slice("foxglove.".length)];
    if (published === undefined) fail(`${channel.topic}: no published JSON schema for ${schema.name}`);
    checks.set(id, ajv.compile(published));
  }
}

const counts = {};
const lengths = new Map();
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const where = `${channel.topic} at ${message.logTime} ns`;
  const validateJson = jsonChannels.get(message.channelId);
  if (validateJson !== undefined) {  // a JSON channel (a plan's /plan): against the log's own schema
    if (!validateJson(JSON.parse(new TextDecoder().decode(message.data)))) {
      fail(`${where}: ${ajv.errorsText(validateJson.errors)}`);
    }
    counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
    continue;
  }
  const type = types.get(message.channelId);
  if (type === undefined) continue;
  const object = type.toObject(type.decode(message.data), {
    longs: Number,
    enums: Number,
    bytes: String,
    defaults: true,
    arrays: true,
  });
  const validate = checks.get(message.channelId);
  if (validate !== undefined) {
    if (!validate(jsonForm(object))) fail(`${where}: ${ajv.errorsText(validate.errors)}`);
  } else {
    const { timestamp, ...fields } = object;
    if (timestamp !== undefined && timestamp !== null) {
      const { seconds, nanos } = timestamp;
      const keys = Object.keys(timestamp).sort().join(",");
      if (keys !== "nanos,seconds" || BigInt(seconds) * 1000000000n + BigInt(nanos) !== message.logTime) {
        fail(`${where}: timestamp ${JSON.stringify(timestamp)} is not the log time`);
      }
    } else if (timestamp === undefined && type.fields.timestamp !== undefined) {
      fail(`${where}: timestamp missing from the decoded message`);
    }
    for (const [field, value] of Object.entries(fields)) {
      const values = Array.isArray(value) ? value : [value];
      if (!values.every((x) => typeof x === "number")) fail(`${where}: ${field} is not numbers`);
      const key = `${channel.topic}.${field}`;
      const length = Array.isArray(value) ? value.length : -1;
      if (!lengths.has(key)) lengths.set(key, length);
      if (lengths.get(key) !== length) fail(`${where}: ${field} changed its length`);
    }
  }
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
}
console.log(JSON.stringify(counts));

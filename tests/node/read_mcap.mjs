// Reads a Scalewatch pass recording with @mcap/core, the TypeScript MCAP reader Foxglove is built
// on, and prints what it found as one JSON object: the header, the channels, message counts
// (counted while reading, and from the statistics record), the metadata records, the /pass record,
// the first block of every pad-load channel (log time and first samples, decoded from base64
// little-endian float32) and the first three preview messages. No Scalewatch code is involved.
//
//   node tests/node/read_mcap.mjs FILE.mcap
import { open } from "node:fs/promises";

import zstd from "@foxglove/wasm-zstd";
import { McapIndexedReader } from "@mcap/core";

const path = process.argv[2];
if (!path) {
  console.error("usage: node read_mcap.mjs FILE.mcap");
  process.exit(2);
}

await zstd.isLoaded;
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buffer = new Uint8Array(Number(length));
    const { bytesRead } = await handle.read(buffer, 0, Number(length), Number(offset));
    return buffer.subarray(0, bytesRead);
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => zstd.decompress(data, Number(size)) },
});

const text = new TextDecoder();
const channels = [...reader.channelsById.values()].map((channel) => {
  const schema = reader.schemasById.get(channel.schemaId);
  return {
    topic: channel.topic,
    messageEncoding: channel.messageEncoding,
    schemaName: schema?.name ?? null,
    schemaEncoding: schema?.encoding ?? null,
    schema: schema ? JSON.parse(text.decode(schema.data)) : null,
    metadata: Object.fromEntries(channel.metadata),
  };
});

const counts = {};
const firstBlocks = {};
const previews = [];
let passRecord = null;
let previousLogTime = -1n;
let inLogTimeOrder = true;
for await (const message of reader.readMessages({ validateCrcs: true })) {
  const topic = reader.channelsById.get(message.channelId).topic;
  counts[topic] = (counts[topic] ?? 0) + 1;
  if (message.logTime < previousLogTime) inLogTimeOrder = false;
  previousLogTime = message.logTime;
  const decoded = () => JSON.parse(text.decode(message.data));
  if (topic.startsWith("/pad_load/") && !(topic in firstBlocks)) {
    const bytes = Buffer.from(decoded().samples, "base64");
    const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    const values = [];
    for (let i = 0; i < Math.min(8, bytes.byteLength / 4); i++) {
      values.push(view.getFloat32(4 * i, true));
    }
    firstBlocks[topic] = { logTime: message.logTime.toString(), count: bytes.byteLength / 4, values };
  } else if (topic === "/preview/pad_load" && previews.length < 3) {
    previews.push({ logTime: message.logTime.toString(), data: decoded() });
  } else if (topic === "/pass") {
    passRecord = decoded();
  }
}

const metadata = {};
for await (const record of reader.readMetadata()) {
  metadata[record.name] = Object.fromEntries(record.metadata);
}
await handle.close();

const statistics = reader.statistics;
console.log(
  JSON.stringify({
    profile: reader.header.profile,
    library: reader.header.library,
    channels,
    counts,
    statistics: statistics && {
      messageCount: statistics.messageCount.toString(),
      channelMessageCounts: Object.fromEntries(
        [...statistics.channelMessageCounts].map(([id, n]) => [
          reader.channelsById.get(id).topic,
          n.toString(),
        ]),
      ),
    },
    metadata,
    pass: passRecord,
    firstBlocks,
    previews,
    inLogTimeOrder,
  }),
);

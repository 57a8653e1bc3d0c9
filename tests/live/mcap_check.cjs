// Reads an MCAP file with npm @mcap/core, twice: McapStreamReader over every record (what a
// tool that reads front to back sees, with the reader's own validation of each record and of
// the chunk CRCs) and McapIndexedReader from the summary (what Foxglove Studio does on open:
// summary CRC, chunk indexes, message indexes), reading every message back through the
// indexes in time order. zstd chunks are decompressed with npm fzstd. Prints one JSON object:
// header, schemas, channels, messages per topic, the first and last message of each topic,
// metadata, and the indexed reader's statistics, chunk count and messages per topic. Usage:
// node mcap_check.cjs FILE; needs FLEXID_WEB_MODULES (report/web/node_modules).
'use strict';
const fs = require('fs');
const path = require('path');
const modules = process.env.FLEXID_WEB_MODULES;
if (!modules) {
  console.error('mcap_check: set FLEXID_WEB_MODULES to report/web/node_modules');
  process.exit(2);
}
const { McapStreamReader, McapIndexedReader } = require(path.join(modules, '@mcap/core'));
const fzstd = require(path.join(modules, 'fzstd'));
const decompressHandlers = {
  zstd: (data, size) => {
    const out = fzstd.decompress(data);
    if (BigInt(out.byteLength) !== size) throw new Error(`zstd chunk of ${out.byteLength} bytes, expected ${size}`);
    return out;
  },
};

(async () => {
  const bytes = fs.readFileSync(process.argv[2]);
  const out = { header: null, schemas: {}, channels: {}, counts: {}, first: {}, last: {},
                metadata: [], records: 0, stream_done: false };
  const reader = new McapStreamReader({ validateCrcs: true, decompressHandlers });
  reader.append(new Uint8Array(bytes.buffer, bytes.byteOffset, bytes.byteLength));
  const decoder = new TextDecoder();
  for (let r; (r = reader.nextRecord()); ) {
    out.records++;
    if (r.type === 'Header') out.header = { profile: r.profile, library: r.library };
    else if (r.type === 'Schema') out.schemas[r.id] = { name: r.name, encoding: r.encoding, data: decoder.decode(r.data) };
    else if (r.type === 'Channel') out.channels[r.id] = { topic: r.topic, schemaId: r.schemaId, messageEncoding: r.messageEncoding };
    else if (r.type === 'Metadata') out.metadata.push({ name: r.name, metadata: Object.fromEntries(r.metadata) });
    else if (r.type === 'Message') {
      const topic = out.channels[r.channelId].topic;
      out.counts[topic] = (out.counts[topic] || 0) + 1;
      const m = { logTime: String(r.logTime), sequence: r.sequence, message: JSON.parse(decoder.decode(r.data)) };
      if (!(topic in out.first)) out.first[topic] = m;
      out.last[topic] = m;
    }
  }
  out.stream_done = reader.done();
  const indexed = await McapIndexedReader.Initialize({
    decompressHandlers,
    readable: {
      size: async () => BigInt(bytes.byteLength),
      read: async (offset, length) => new Uint8Array(bytes.buffer, bytes.byteOffset + Number(offset), Number(length)),
    },
  });
  const st = indexed.statistics;
  const byIndex = {};
  let previous = -1n, ordered = true;
  for await (const m of indexed.readMessages({ validateCrcs: true })) {
    const topic = indexed.channelsById.get(m.channelId).topic;
    byIndex[topic] = (byIndex[topic] || 0) + 1;
    if (m.logTime < previous) ordered = false;
    previous = m.logTime;
  }
  out.indexed = {
    chunks: indexed.chunkIndexes.length,
    compression: [...new Set(indexed.chunkIndexes.map((c) => c.compression))],
    counts: byIndex,
    time_ordered: ordered,
    metadata: indexed.metadataIndexes.map((m) => m.name),
    channels: [...indexed.channelsById.values()].map((c) => c.topic),
    messageCount: st ? String(st.messageCount) : null,
    channelMessageCounts: st ? Object.fromEntries([...st.channelMessageCounts].map(([k, v]) => [k, String(v)])) : null,
  };
  process.stdout.write(JSON.stringify(out) + '\n');
})().catch((e) => {
  console.error('mcap_check: ' + (e && e.stack ? e.stack : e));
  process.exit(1);
});

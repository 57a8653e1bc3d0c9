// Connects to a running `flexid rig ... --serve` and prints one JSON object for
// tests/cli/live_test.cpp:
//   foxglove: what npm @foxglove/ws-protocol's FoxgloveClient (over npm ws) saw in WINDOW s:
//             serverInfo, the advertised topics, messages per topic, the first message of each
//   page:     headless Chromium (playwright-core) on the live page: ms from the navigation's
//             start to the first time value shown (measured outside, and by the page itself:
//             performance.now() when it showed the value, and when its WebSocket opened), the
//             values seen in the next second, the plots drawn, console errors
//   stalled:  with --stall: a second WebSocket client that subscribes to everything and then
//             stops reading (its socket paused), kept open until the server closes it; with
//             --stall-only nothing else is done (no browser, no reading client): the stall is
//             held for --hold S seconds (default 10), then the object is printed
//   reconnect: with --reconnect S, only the page: it is loaded during one run and watched for up
//             to S seconds until it has reconnected to the next run on the same address and
//             shows that run's values (sessions, reconnections, the first run's last time and
//             the times shown after, plots, console errors other than the refused
//             reconnection attempts between the runs)
// Usage: node live_check.cjs URL [--stall | --stall-only [--hold S] | --reconnect S]
// [--window S]; needs FLEXID_WEB_MODULES.
'use strict';
const path = require('path');
const modules = process.env.FLEXID_WEB_MODULES;
if (!modules) {
  console.error('live_check: set FLEXID_WEB_MODULES to report/web/node_modules');
  process.exit(2);
}
const { FoxgloveClient } = require(path.join(modules, '@foxglove/ws-protocol'));
const WebSocket = require(path.join(modules, 'ws'));
const { chromium } = require(path.join(modules, 'playwright-core'));

const url = process.argv[2];
const stallOnly = process.argv.includes('--stall-only');
const stall = stallOnly || process.argv.includes('--stall');
const wi = process.argv.indexOf('--window');
const windowS = wi > 0 ? Number(process.argv[wi + 1]) : 2;
const wsUrl = url.replace(/^http/, 'ws');
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function foxglove() {
  return new Promise((resolve) => {
    const out = { serverInfo: null, topics: [], counts: {}, first: {}, errors: [] };
    const client = new FoxgloveClient({ ws: new WebSocket(wsUrl, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
    const topicOf = new Map();
    client.on('error', (e) => out.errors.push(String(e)));
    client.on('serverInfo', (info) => { out.serverInfo = info; });
    client.on('advertise', (channels) => {
      for (const c of channels) {
        out.topics.push({ topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
                          schemaEncoding: c.schemaEncoding });
        topicOf.set(client.subscribe(c.id), c.topic);
      }
    });
    client.on('message', ({ subscriptionId, timestamp, data }) => {
      const topic = topicOf.get(subscriptionId);
      out.counts[topic] = (out.counts[topic] || 0) + 1;
      if (!(topic in out.first)) {
        out.first[topic] = { timestamp: String(timestamp),
                             message: JSON.parse(new TextDecoder().decode(data)) };
      }
    });
    setTimeout(() => { client.close(); resolve(out); }, windowS * 1000);
  });
}

function stalledClient(info) {
  const ws = new WebSocket(wsUrl, ['foxglove.websocket.v1']);
  ws.on('message', (data, isBinary) => {
    if (isBinary) {
      // The run's messages flow: from now on nothing is read, and the server's writes to this
      // client fill its socket.
      if (info.read_before_pause++ === 0) ws._socket.pause();
      return;
    }
    const m = JSON.parse(data.toString());
    if (m.op === 'advertise') {  // one per channel when connected before the run starts
      info.subscribed += m.channels.length;
      ws.send(JSON.stringify({ op: 'subscribe',
                               subscriptions: m.channels.map((c) => ({ id: c.id, channelId: c.id })) }));
    }
  });
  ws.on('error', () => {});
  return ws;
}

async function page() {
  const browser = await chromium.launch({
    executablePath: process.env.FLEXID_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu'],
  });
  const out = { console: [], first_value_ms: null, values: [], plots: 0 };
  try {
    const p = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
    p.on('console', (m) => { if (m.type() === 'error') out.console.push(m.text()); });
    p.on('pageerror', (e) => out.console.push(String(e)));
    const t0 = Date.now();
    await p.goto(url);
    for (;;) {
      const v = await p.textContent('#live-time');
      if (v && isFinite(Number(v))) { out.first_value_ms = Date.now() - t0; out.values.push(Number(v)); break; }
      if (Date.now() - t0 > 5000) break;
      await sleep(20);
    }
    const t1 = Date.now();
    while (Date.now() - t1 < 1000) {
      await sleep(100);
      const v = Number(await p.textContent('#live-time'));
      if (isFinite(v) && v !== out.values[out.values.length - 1]) out.values.push(v);
    }
    out.plots = await p.evaluate(() => (window.flexidLive ? window.flexidLive.plots.length : 0));
    // The page's own clock: from its navigation start to the WebSocket's open and the first
    // value shown.
    out.page_first_value_ms = await p.evaluate(() => window.flexidLive && window.flexidLive.first_value_ms);
    out.page_open_ms = await p.evaluate(() => window.flexidLive && window.flexidLive.open_ms);
    out.state = await p.textContent('#live-state');
    out.connection = await p.textContent('#live-connection');
  } finally {
    await browser.close();
  }
  return out;
}

async function reconnect(limitS) {
  const browser = await chromium.launch({
    executablePath: process.env.FLEXID_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu'],
  });
  const out = { console: [], refused: 0, first_run_last_t: null, second_run_t: [], sessions: 0,
                reconnects: 0, plots: 0, connection: null };
  try {
    const p = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
    p.on('console', (m) => {
      if (m.type() !== 'error') return;
      // Between the runs nothing listens: each attempt is refused, and Chromium says so.
      if (/WebSocket connection to .* failed/.test(m.text())) out.refused++;
      else out.console.push(m.text());
    });
    p.on('pageerror', (e) => out.console.push(String(e)));
    await p.goto(url);
    const live = () => p.evaluate(() => ({
      sessions: window.flexidLive.sessions, reconnects: window.flexidLive.reconnects,
      t: window.flexidLive.t.length ? window.flexidLive.t[window.flexidLive.t.length - 1] : null,
      plots: window.flexidLive.plots.length,
    }));
    const t0 = Date.now();
    for (; Date.now() - t0 < limitS * 1000; await sleep(100)) {
      const s = await live();
      if (s.sessions <= 1) {
        if (s.t !== null) out.first_run_last_t = s.t;
        continue;
      }
      if (s.t !== null && (out.second_run_t.length === 0 ||
                           s.t !== out.second_run_t[out.second_run_t.length - 1])) {
        out.second_run_t.push(s.t);
      }
      Object.assign(out, { sessions: s.sessions, reconnects: s.reconnects, plots: s.plots });
      if (out.second_run_t.length >= 3) break;
    }
    out.connection = await p.textContent('#live-connection');
  } finally {
    await browser.close();
  }
  return out;
}

(async () => {
  const ri = process.argv.indexOf('--reconnect');
  if (ri > 0) {
    process.stdout.write(JSON.stringify({ reconnect: await reconnect(Number(process.argv[ri + 1])) }) + '\n');
    process.exit(0);
  }
  const info = { subscribed: 0, read_before_pause: 0 };
  const stalled = stall ? stalledClient(info) : null;
  if (stallOnly) {
    // A paused socket does not see the server close it either: hold the stall for --hold s
    // (longer than the run), then report.
    const hi = process.argv.indexOf('--hold');
    const holdS = hi > 0 ? Number(process.argv[hi + 1]) : 10;
    setTimeout(() => {
      process.stdout.write(JSON.stringify({ stalled: info }) + '\n');
      process.exit(0);
    }, holdS * 1000);
    return;
  }
  const [fox, pg] = await Promise.all([foxglove(), page()]);
  process.stdout.write(JSON.stringify({ foxglove: fox, page: pg, stalled: !!stalled }) + '\n');
  // The stalled client stays connected (never reading) until the caller's run ends.
  if (!stalled) process.exit(0);
  setTimeout(() => process.exit(0), 60000);
  stalled.on('close', () => process.exit(0));
})().catch((e) => {
  console.error('live_check: ' + (e && e.stack ? e.stack : e));
  process.exit(1);
});

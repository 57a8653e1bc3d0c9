// flexid's live view (docs/live.md): served by `flexid rig run|excite --serve`, this page
// connects back to its server with the Foxglove WebSocket protocol (subprotocol
// foxglove.websocket.v1), subscribes to every advertised topic and shows the last seconds of
// the run: tip, joint and torque against their references, loop latency, the live-RLS modes and
// the safety state. uPlot (inlined before this script) draws; nothing is fetched from elsewhere.
// When the connection closes (the run ended, or the network dropped it) the page reconnects,
// 0.5 s after the close and backing off to 5 s; a server with another sessionId is the next run
// on that address, and the page starts over with it, as a scope does when the model restarts.
(function () {
  'use strict';

  const WINDOW_S = 10;        // seconds of signals kept on screen
  const REDRAW_MS = 50;       // at most 20 redraws a second
  const RETRY_FIRST_MS = 500;  // first reconnection attempt after a close
  const RETRY_MAX_MS = 5000;   // attempts back off to one every 5 s
  const FONT = '13px system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif';
  const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b'];

  // Each plot: the columns it shows when the run logs them (measured solid, desired dashed).
  const PLOTS = [
    { id: 'live-tip', title: 'Tip', unit: 'm', series: [['tip_m', 'tip', false], ['tip_ref_m', 'tip desired', true]] },
    { id: 'live-joint', title: 'Joint angle', unit: 'rad',
      series: [['joint_angle_rad', 'joint', false], ['joint_ref_rad', 'joint reference', true]] },
    { id: 'live-torque', title: 'Torque', unit: 'N m',
      series: [['torque_Nm', 'applied', false], ['torque_cmd_Nm', 'commanded', true]] },
    { id: 'live-latency', title: 'Loop latency', unit: 'ms', scale: 1e3,
      series: [['ctrl_latency_s', 'sensor to command', false]] },
    { id: 'live-gamma', title: 'Path variable', unit: '', series: [['ctrl_gamma_1', 'gamma', false]] },
  ];

  const state = {
    channels: new Map(),   // channel id -> topic
    columns: null,         // signal columns, from the first message
    t: [],                 // time [s] of the kept samples
    values: new Map(),     // column -> array
    plots: [],             // {spec, uplot, cols}
    dirty: false,
    messages: 0,
    session: undefined,    // the server's sessionId: one per run
    sessions: 0,           // runs seen by this page
    reconnects: 0,         // connections opened after the first
    retry_ms: RETRY_FIRST_MS,
  };
  window.flexidLive = state;  // for tests and the console

  const $ = (id) => document.getElementById(id);
  function fmt(v, digits) {
    if (v == null || !isFinite(v)) return '—';
    return String(Number(v.toPrecision(digits || 5)));
  }
  function note(text) { $('messages').textContent = text; }

  function makePlots(columns) {
    const host = $('plots');
    for (const spec of PLOTS) {
      const cols = spec.series.filter((s) => columns.includes(s[0]));
      if (!cols.length) continue;
      const div = document.createElement('div');
      div.id = spec.id;
      host.appendChild(div);
      const width = () => Math.max(320, div.clientWidth || 560);
      const u = new uPlot({
        width: width(), height: 260, title: spec.title,
        scales: { x: { time: false } },
        axes: [
          { label: 'time [s]', font: FONT, labelFont: 'bold ' + FONT, grid: { stroke: '#e4e4e4' } },
          { label: spec.unit, font: FONT, labelFont: 'bold ' + FONT, size: 70, grid: { stroke: '#e4e4e4' } },
        ],
        series: [{ label: 'time [s]', value: (uu, v) => fmt(v, 6) }].concat(cols.map((c, i) => ({
          label: c[1], stroke: PALETTE[i % PALETTE.length], width: 1.5, dash: c[2] ? [6, 4] : undefined,
          points: { show: false }, value: (uu, v) => fmt(v),
        }))),
      }, [[]].concat(cols.map(() => [])), div);
      const resize = new ResizeObserver(() => u.setSize({ width: width(), height: 260 }));
      resize.observe(div);
      state.plots.push({ spec, uplot: u, cols, resize });
    }
  }

  // A new run: its columns may differ (another controller), so the plots are made again.
  function startOver() {
    for (const p of state.plots) {
      p.resize.disconnect();  // before destroy: a resize must not reach a destroyed plot
      p.uplot.destroy();
    }
    $('plots').replaceChildren();
    state.plots = [];
    state.columns = null;
    state.t = [];
    state.values = new Map();
    state.channels = new Map();
    for (const id of ['live-time', 'live-state', 'live-trip', 'live-misses', 'live-latency',
                      'live-samples', 'live-modes', 'live-trace']) {
      if ($(id)) $(id).textContent = '-';
    }
    state.dirty = false;
  }

  function onSignals(msg) {
    if (!state.columns) {
      state.columns = Object.keys(msg);
      for (const c of state.columns) state.values.set(c, []);
      makePlots(state.columns);
    }
    const t = msg.time_s;
    state.t.push(t);
    for (const c of state.columns) state.values.get(c).push(msg[c] == null ? null : msg[c]);
    // Keep the last WINDOW_S seconds (trim in blocks: cheap amortized).
    if (state.t.length > 64 && state.t[0] < t - WINDOW_S - 1) {
      let k = 0;
      while (k < state.t.length && state.t[k] < t - WINDOW_S) k++;
      state.t.splice(0, k);
      for (const a of state.values.values()) a.splice(0, k);
    }
    $('live-time').textContent = fmt(t, 6);
    // Milliseconds from the page's navigation start to the first value shown (tests read it).
    if (state.first_value_ms === undefined) state.first_value_ms = performance.now();
    state.dirty = true;
  }

  function onStatus(msg) {
    const el = $('live-state');
    el.textContent = msg.state;
    el.className = msg.state === 'running' ? 'state-running'
                 : msg.state === 'ramping down' ? 'state-tripped' : 'state-stopped';
    $('live-trip').textContent = msg.trip + (msg.torque_limited ? ' (torque limited)' : '');
    $('live-misses').textContent = String(msg.deadline_misses);
    $('live-latency').textContent = fmt(msg.max_latency_s * 1e6, 4);
    $('live-samples').textContent = String(msg.samples);
    if (msg.stop_reason) note('run ended: ' + msg.stop_reason);
  }

  function onRls(msg) {
    const modes = msg.frequencies_hz.map((f, i) => fmt(f, 4) + ' (' + fmt(msg.damping_ratios[i], 3) + ')');
    $('live-modes').textContent = modes.length ? modes.join(', ') : 'none yet';
    $('live-trace').textContent = fmt(msg.covariance_trace, 4);
  }

  function redraw() {
    if (state.dirty) {
      state.dirty = false;
      for (const p of state.plots) {
        const scale = p.spec.scale || 1;
        const data = [state.t].concat(p.cols.map((c) => {
          const v = state.values.get(c[0]);
          return scale === 1 ? v : v.map((x) => (x == null ? null : x * scale));
        }));
        p.uplot.setData(data);
      }
    }
    setTimeout(redraw, REDRAW_MS);
  }

  function connect() {
    const ws = new WebSocket('ws://' + location.host + '/', ['foxglove.websocket.v1']);
    ws.binaryType = 'arraybuffer';
    const decoder = new TextDecoder();
    let opened = false;
    ws.onopen = () => {
      opened = true;
      $('live-connection').textContent = 'connected';
      if (state.open_ms === undefined) state.open_ms = performance.now();
      else state.reconnects++;
      state.retry_ms = RETRY_FIRST_MS;
    };
    ws.onclose = () => {
      const wait = state.retry_ms;
      state.retry_ms = Math.min(RETRY_MAX_MS, state.retry_ms * 2);
      $('live-connection').textContent = 'closed; reconnecting every ' + fmt(wait / 1000, 2) + ' s';
      if (opened && $('live-state').textContent !== 'stopped') {
        note('connection closed: the run has ended or the server stopped; waiting for the next run');
      }
      setTimeout(connect, wait);
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === 'string') {
        const m = JSON.parse(ev.data);
        if (m.op === 'serverInfo') {
          if (state.session !== undefined && m.sessionId !== state.session) {
            startOver();
            note('a new run on this address');
          }
          if (m.sessionId !== state.session) state.sessions++;
          state.session = m.sessionId;
        } else if (m.op === 'advertise') {
          const subs = [];
          for (const c of m.channels) {
            state.channels.set(c.id, c.topic);
            subs.push({ id: c.id, channelId: c.id });
          }
          ws.send(JSON.stringify({ op: 'subscribe', subscriptions: subs }));
        } else if (m.op === 'status') {
          note(m.message);
        }
        return;
      }
      const view = new DataView(ev.data);
      if (view.getUint8(0) !== 1) return;  // only message data is expected
      const topic = state.channels.get(view.getUint32(1, true));  // subscription id = channel id
      const msg = JSON.parse(decoder.decode(new Uint8Array(ev.data, 13)));
      state.messages++;
      if (topic === '/rig/signals') onSignals(msg);
      else if (topic === '/rig/status') onStatus(msg);
      else if (topic === '/rig/rls') onRls(msg);
    };
  }

  connect();
  redraw();
})();

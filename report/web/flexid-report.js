// flexid's interactive report plots (docs/reports.md). Each <figure class="plot" data-plot>
// carries its data as JSON in a <script type="application/json" class="plot-data"> (written by
// report/src/html.cpp, format in docs/reports.md); this script draws every such figure with
// uPlot, which is inlined before it. Nothing is fetched: the report works offline.
//
// Interaction (as in MATLAB figures and plotly): drag to zoom (x on time and frequency plots,
// a box on x-y plots), mouse wheel to zoom about the cursor, shift-drag or middle-drag to pan,
// double-click to reset; the legend shows the values under the cursor and a click on an entry
// hides or shows that series. Full-resolution data is embedded; uPlot decimates per pixel
// column only when drawing.
(function () {
  'use strict';

  const FONT_PX = 13;  // Text stays >= 12 px at 1280-1920 px windows (issue 20).
  const FONT = FONT_PX + 'px system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif';
  const LABEL_FONT = 'bold ' + FONT;
  const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e',
                   '#8c564b', '#e377c2', '#17becf', '#7f7f7f', '#bcbd22'];
  const PRINT_WIDTH_PX = 700;  // A4 portrait at 96 dpi within the page's print margins.

  const plots = [];  // {figure, spec, uplot, mode}: read by tests and from the console.
  window.flexidPlots = plots;

  function fmt(v) {
    if (v == null || !isFinite(v)) return '—';
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e6)) return v.toExponential(4);
    return String(Number(v.toPrecision(6)));
  }

  function column(spec, i) {
    return spec.columns[i];
  }

  function strictlyIncreasing(xs) {
    let prev = -Infinity;
    for (const x of xs) {
      if (x == null) return false;
      if (!(x > prev)) return false;
      prev = x;
    }
    return true;
  }

  function finiteExtent(values, into) {
    for (const v of values) {
      if (v == null || !isFinite(v)) continue;
      if (v < into[0]) into[0] = v;
      if (v > into[1]) into[1] = v;
    }
    return into;
  }

  function colour(spec, i) {
    return spec.series[i].color || PALETTE[i % PALETTE.length];
  }

  // Width reserved for an axis' tick labels: measured, so that long labels are never clipped.
  function axisSize(self, values, axisIdx, cycleNum) {
    const axis = self.axes[axisIdx];
    if (cycleNum > 1) return axis._size;
    let size = axis.ticks.size + axis.gap;
    let longest = '';
    for (const v of values || []) if (v != null && String(v).length > longest.length) longest = String(v);
    if (longest !== '') {
      self.ctx.font = axis.font[0];
      size += self.ctx.measureText(longest).width / devicePixelRatio;
    }
    return Math.ceil(size) + 4;
  }

  function axes(spec, xyMode) {
    const common = {
      font: FONT, labelFont: LABEL_FONT, stroke: '#222', labelSize: FONT_PX + 10,
      grid: { stroke: '#e4e4e4', width: 1 }, ticks: { stroke: '#bbb', width: 1, size: 5 },
    };
    return [
      Object.assign({}, common, { label: spec.x_label, space: 70 }),
      Object.assign({}, common, { label: spec.y_label, size: axisSize, space: 40 }),
    ];
  }

  function scaleOptions(log) {
    return log ? { distr: 3, log: 10 } : { distr: 1 };
  }

  // Dashed reference lines (+-99 % bounds, deadlines, tf) and, on x-y plots, the unit circle and
  // the markers of point series (uPlot draws only round points; pole-zero maps want x and o).
  function drawOverlay(u, spec, xyMode) {
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.lineWidth = 1.2 * devicePixelRatio;
    ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
    ctx.strokeStyle = '#777';
    for (const h of spec.hlines) {
      const y = u.valToPos(h, 'y', true);
      ctx.beginPath(); ctx.moveTo(left, y); ctx.lineTo(left + width, y); ctx.stroke();
    }
    for (const v of spec.vlines) {
      const x = u.valToPos(v, 'x', true);
      ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
    }
    if (spec.hlines.length && spec.hlines_label) {
      ctx.setLineDash([]);
      ctx.fillStyle = '#555';
      ctx.font = FONT.replace(FONT_PX + 'px', Math.round(FONT_PX * devicePixelRatio) + 'px');
      ctx.textAlign = 'right';
      ctx.fillText(spec.hlines_label, left + width - 6 * devicePixelRatio,
                   u.valToPos(Math.max(...spec.hlines), 'y', true) - 4 * devicePixelRatio);
    }
    if (xyMode && spec.unit_circle) {
      ctx.setLineDash([4 * devicePixelRatio, 3 * devicePixelRatio]);
      ctx.strokeStyle = '#999';
      ctx.beginPath();
      for (let k = 0; k <= 256; k++) {
        const a = 2 * Math.PI * k / 256;
        const x = u.valToPos(Math.cos(a), 'x', true), y = u.valToPos(Math.sin(a), 'y', true);
        if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      }
      ctx.stroke();
    }
    ctx.setLineDash([]);
    if (xyMode) {
      const r = 5 * devicePixelRatio;
      ctx.lineWidth = 1.8 * devicePixelRatio;
      spec.series.forEach((s, i) => {
        if (s.style !== 'points' || !u.series[i + 1].show) return;
        const xs = column(spec, s.x), ys = column(spec, s.y);
        ctx.strokeStyle = colour(spec, i);
        ctx.beginPath();
        for (let k = 0; k < xs.length; k++) {
          if (xs[k] == null || ys[k] == null) continue;
          const x = u.valToPos(xs[k], 'x', true), y = u.valToPos(ys[k], 'y', true);
          if (s.marker === 6 || s.marker === 7) {
            ctx.moveTo(x + r, y); ctx.arc(x, y, r, 0, 2 * Math.PI);
          } else if (s.marker === 1) {
            ctx.moveTo(x - r, y); ctx.lineTo(x + r, y); ctx.moveTo(x, y - r); ctx.lineTo(x, y + r);
          } else {
            ctx.moveTo(x - r, y - r); ctx.lineTo(x + r, y + r);
            ctx.moveTo(x - r, y + r); ctx.lineTo(x + r, y - r);
          }
        }
        ctx.stroke();
        if (s.marker === 7) { ctx.fillStyle = colour(spec, i); ctx.fill(); }
      });
    }
    ctx.restore();
  }

  // Mouse wheel zoom about the cursor and shift-/middle-drag pan, on the axes a plot zooms.
  function interactions(u, zoomY) {
    const over = u.over;
    const keys = zoomY ? ['x', 'y'] : ['x'];
    over.addEventListener('wheel', (e) => {
      e.preventDefault();
      const factor = e.deltaY < 0 ? 0.8 : 1.25;
      const rect = over.getBoundingClientRect();
      const pos = { x: e.clientX - rect.left, y: e.clientY - rect.top };
      u.batch(() => {
        for (const k of keys) {
          const sc = u.scales[k];
          const c = u.posToVal(k === 'x' ? pos.x : pos.y, k);
          if (sc.distr === 3) {
            const lc = Math.log10(c), lmin = Math.log10(sc.min), lmax = Math.log10(sc.max);
            u.setScale(k, { min: 10 ** (lc - (lc - lmin) * factor), max: 10 ** (lc + (lmax - lc) * factor) });
          } else {
            u.setScale(k, { min: c - (c - sc.min) * factor, max: c + (sc.max - c) * factor });
          }
        }
      });
    }, { passive: false });
    over.addEventListener('mousedown', (e) => {
      if (!(e.shiftKey || e.button === 1)) return;
      e.preventDefault();
      e.stopPropagation();
      const start = { x: e.clientX, y: e.clientY };
      const from = {};
      for (const k of keys) from[k] = { min: u.scales[k].min, max: u.scales[k].max };
      const move = (m) => {
        u.batch(() => {
          for (const k of keys) {
            const dPx = k === 'x' ? m.clientX - start.x : m.clientY - start.y;
            const span = k === 'x' ? u.bbox.width : u.bbox.height;
            const sc = u.scales[k];
            const sign = k === 'x' ? -1 : 1;
            const frac = sign * dPx * devicePixelRatio / span;
            if (sc.distr === 3) {
              const lmin = Math.log10(from[k].min), lmax = Math.log10(from[k].max);
              const d = (lmax - lmin) * frac;
              u.setScale(k, { min: 10 ** (lmin + d), max: 10 ** (lmax + d) });
            } else {
              const d = (from[k].max - from[k].min) * frac;
              u.setScale(k, { min: from[k].min + d, max: from[k].max + d });
            }
          }
        });
      };
      const up = () => {
        window.removeEventListener('mousemove', move, true);
        window.removeEventListener('mouseup', up, true);
      };
      window.addEventListener('mousemove', move, true);
      window.addEventListener('mouseup', up, true);
    }, true);
  }

  // x-y plots (pole-zero maps): the nearest marker under the cursor, read out below the plot.
  function xyReadout(u, spec, figure) {
    const out = document.createElement('div');
    out.className = 'plot-readout';
    out.textContent = ' ';
    figure.querySelector('.plot-host').appendChild(out);
    u.over.addEventListener('mousemove', (e) => {
      const rect = u.over.getBoundingClientRect();
      const px = e.clientX - rect.left, py = e.clientY - rect.top;
      let best = null, bestD = 12 * 12;
      spec.series.forEach((s, i) => {
        if (!u.series[i + 1].show) return;
        const xs = column(spec, s.x), ys = column(spec, s.y);
        for (let k = 0; k < xs.length; k++) {
          if (xs[k] == null || ys[k] == null) continue;
          const dx = u.valToPos(xs[k], 'x') - px, dy = u.valToPos(ys[k], 'y') - py;
          const d = dx * dx + dy * dy;
          if (d < bestD) { bestD = d; best = { s, x: xs[k], y: ys[k] }; }
        }
      });
      out.textContent = best
        ? best.s.label + ': ' + spec.x_label + ' ' + fmt(best.x) + ', ' + spec.y_label + ' ' + fmt(best.y)
        : ' ';
    });
  }

  function hasFinitePoint(spec) {
    return spec.series.some((s) => {
      const xs = column(spec, s.x), ys = column(spec, s.y);
      for (let k = 0; k < xs.length; k++) if (xs[k] != null && ys[k] != null) return true;
      return false;
    });
  }

  function create(figure) {
    const spec = JSON.parse(figure.querySelector('script.plot-data').textContent);
    const host = figure.querySelector('.plot-host');
    if (!hasFinitePoint(spec)) {
      host.textContent = 'No finite data to plot.';
      return;
    }
    const xyMode = spec.xy_plane || spec.series.some((s) => !strictlyIncreasing(column(spec, s.x)));
    const width = () => Math.max(320, host.clientWidth);
    const opts = {
      width: width(),
      height: spec.height,
      title: spec.title,
      axes: axes(spec, xyMode),
      legend: { live: !xyMode },
      hooks: { draw: [(u) => drawOverlay(u, spec, xyMode)] },
    };
    let data;
    if (!xyMode) {
      const tables = spec.series.map((s) => [column(spec, s.x), column(spec, s.y)]);
      data = tables.length === 1 ? tables[0] : uPlot.join(tables);
      opts.mode = 1;
      opts.scales = { x: Object.assign({ time: false }, scaleOptions(spec.log_x)),
                      y: scaleOptions(spec.log_y) };
      if (spec.hlines.length && !spec.log_y) {
        // Keep the reference lines (+-99 % bounds) in view.
        const hmin = Math.min(...spec.hlines), hmax = Math.max(...spec.hlines);
        opts.scales.y.range = (u, min, max) =>
          uPlot.rangeNum(Math.min(min == null ? hmin : min, hmin), Math.max(max == null ? hmax : max, hmax), 0.1, true);
      }
      opts.series = [{ label: spec.x_label, value: (u, v) => fmt(v) }].concat(spec.series.map((s, i) => ({
        label: s.label,
        stroke: colour(spec, i),
        width: 1.5,
        dash: s.dashed ? [6, 4] : undefined,
        spanGaps: false,
        points: s.style === 'points' ? { show: true, size: 7, width: 1, fill: colour(spec, i) } : { show: false },
        value: (u, v) => fmt(v),
        paths: s.style === 'points' ? () => null
             : s.style === 'steps' ? uPlot.paths.stepped({ align: 1 })
             : s.style === 'impulses' ? uPlot.paths.bars({ size: [0.25, 6, 1], align: 0 })
             : uPlot.paths.linear(),
        fill: s.style === 'impulses' ? colour(spec, i) : undefined,
        fillTo: s.style === 'impulses' ? 0 : undefined,
      })));
      if (/^time/i.test(spec.x_label)) opts.cursor = { sync: { key: 'flexid-time' } };
    } else {
      data = [null].concat(spec.series.map((s) => [column(spec, s.x), column(spec, s.y)]));
      const ex = [Infinity, -Infinity], ey = [Infinity, -Infinity];
      spec.series.forEach((s) => { finiteExtent(column(spec, s.x), ex); finiteExtent(column(spec, s.y), ey); });
      if (spec.unit_circle) { finiteExtent([-1, 1], ex); finiteExtent([-1, 1], ey); }
      const pad = (e) => {
        const span = e[1] - e[0] || Math.abs(e[0]) || 1;
        return [e[0] - 0.06 * span, e[1] + 0.06 * span];
      };
      const px = pad(ex), py = pad(ey);
      // Equal axes: the same data units per pixel on x and y, about the centre of the data.
      const range = (axis) => (u, min, max) => {
        if (min != null && max != null && isFinite(min) && isFinite(max) && min < max) return [min, max];  // zoomed or panned
        if (!spec.equal_axes || !u.bbox.width || !u.bbox.height) return axis === 'x' ? px : py;
        const perPx = Math.max((px[1] - px[0]) / u.bbox.width, (py[1] - py[0]) / u.bbox.height);
        const e = axis === 'x' ? px : py, n = axis === 'x' ? u.bbox.width : u.bbox.height;
        const c = (e[0] + e[1]) / 2;
        return [c - perPx * n / 2, c + perPx * n / 2];
      };
      opts.mode = 2;
      opts.scales = { x: { time: false, auto: false, range: range('x') }, y: { auto: false, range: range('y') } };
      opts.cursor = { points: { show: false }, drag: { x: true, y: true, uni: 20 } };
      opts.series = [null].concat(spec.series.map((s, i) => ({
        label: s.label,
        stroke: colour(spec, i),
        width: s.style === 'points' ? 0 : 1.5,
        dash: s.dashed ? [6, 4] : undefined,
        facets: [{ scale: 'x', auto: false }, { scale: 'y', auto: false }],
        points: { show: false },
        paths: s.style === 'points' ? () => null : uPlot.paths.linear(),
      })));
    }
    const u = new uPlot(opts, data, host);
    interactions(u, xyMode);
    if (xyMode) {
      xyReadout(u, spec, figure);
      // Double-click restores the initial view (uPlot's own reset covers x only).
      u.over.addEventListener('dblclick', () => u.batch(() => {
        u.setScale('x', { min: null, max: null });
        u.setScale('y', { min: null, max: null });
      }));
    }
    if (typeof ResizeObserver !== 'undefined') {
      let last = host.clientWidth;
      new ResizeObserver(() => {
        if (host.clientWidth !== last) { last = host.clientWidth; u.setSize({ width: width(), height: spec.height }); }
      }).observe(host);
    }
    plots.push({ figure, spec, uplot: u, mode: xyMode ? 'xy' : 'x' });
  }

  // Tables of class "sortable": a click on a header sorts by that column (numbers as numbers,
  // "—" last), a second click reverses; the header carries aria-sort.
  function sortable(table) {
    const headers = table.tHead ? Array.from(table.tHead.rows[0].cells) : [];
    const body = table.tBodies[0];
    headers.forEach((th, col) => {
      th.title = 'Sort by this column';
      th.addEventListener('click', () => {
        const dir = th.getAttribute('aria-sort') === 'ascending' ? -1 : 1;
        headers.forEach((h) => h.removeAttribute('aria-sort'));
        th.setAttribute('aria-sort', dir === 1 ? 'ascending' : 'descending');
        const key = (row) => {
          const text = row.cells[col] ? row.cells[col].textContent.trim() : '';
          const num = parseFloat(text);
          return { text, num: /^[-+]?(\d|\.\d)/.test(text) && isFinite(num) ? num : null };
        };
        const rows = Array.from(body.rows).map((r, i) => ({ r, i, k: key(r) }));
        rows.sort((a, b) => {
          const an = a.k.num, bn = b.k.num;
          let c;
          if (an !== null && bn !== null) c = an - bn;
          else if (an !== null) c = -dir;  // numbers before text and dashes, either way
          else if (bn !== null) c = dir;
          else c = a.k.text.localeCompare(b.k.text);
          return c * dir || a.i - b.i;
        });
        for (const x of rows) body.appendChild(x.r);
      });
    });
  }

  function init() {
    for (const table of document.querySelectorAll('table.sortable')) sortable(table);
    for (const figure of document.querySelectorAll('figure.plot[data-plot]')) {
      try {
        create(figure);
      } catch (err) {
        figure.querySelector('.plot-host').textContent = 'This plot could not be drawn: ' + err;
        throw err;
      }
    }
    // Print (A4): plots drawn at the printable width, restored afterwards. Both the print events
    // and the print media query, which fires when print media are emulated as well.
    const toPrint = () => {
      for (const p of plots) p.uplot.setSize({ width: Math.min(PRINT_WIDTH_PX, p.uplot.width), height: p.spec.height });
    };
    const toScreen = () => {
      for (const p of plots) p.uplot.setSize({ width: Math.max(320, p.figure.querySelector('.plot-host').clientWidth), height: p.spec.height });
    };
    window.addEventListener('beforeprint', toPrint);
    window.addEventListener('afterprint', toScreen);
    if (window.matchMedia) {
      window.matchMedia('print').addEventListener('change', (e) => (e.matches ? toPrint() : toScreen()));
    }
  }

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', init);
  else init();
})();

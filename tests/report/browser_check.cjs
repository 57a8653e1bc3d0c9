// Opens a flexid report in headless Chromium (Debian's /usr/bin/chromium, driven by
// playwright-core from report/web/node_modules over the DevTools protocol) and prints one JSON
// object with what a reader would see, for tests/cli/report_test.cpp to check:
//   console:  console errors and uncaught exceptions
//   plots:    per <figure class="plot">: id, rendering (canvas|svg|none), the series drawn and
//             their finite points (interactive plots, from the page's uPlot instances), and the
//             canvas' on-screen scale (CSS px per canvas px)
//   min_text_px: the smallest text in any plot on screen: canvas axis fonts times their scale,
//             legend and read-out text from computed styles, SVG text times getScreenCTM
//   zoom:     with --zoom ID: x range of plot ID before and after a mouse drag across its middle
//             third, and after a wheel step and a double-click
//   toggle:   with --toggle ID: whether a click on the plot's first legend entry hid its series
//   hover:    with --hover ID (repeatable): on a time/frequency plot, the legend's read-out with
//             the cursor at the plot's middle (its x, the expected x there, the series' values);
//             on an x-y plot, the read-out with the cursor on the first marker
//   sort:     with --sort TABLE_ID:COLUMN: the column's cells after one and two header clicks
//   screenshot: with --screenshot PNG: written at the window size
//   print:    with --print PDF: under print media laid out at A4's printable width, the widest
//             plot canvas and table [CSS px]; then the A4 PDF Chromium prints (its page count)
// Usage: node browser_check.cjs REPORT.html [--width PX] [--zoom ID] [--toggle ID] [--hover ID]
//        [--sort TABLE:COL] [--screenshot PNG] [--print PDF]; needs FLEXID_WEB_MODULES (report/web/node_modules).
'use strict';
const path = require('path');
const modules = process.env.FLEXID_WEB_MODULES;
if (!modules) {
  console.error('browser_check: set FLEXID_WEB_MODULES to report/web/node_modules');
  process.exit(2);
}
const { chromium } = require(path.join(modules, 'playwright-core'));

function parseArgs(argv) {
  const a = { width: 1280 };
  for (let i = 0; i < argv.length; i++) {
    const k = argv[i];
    if (k === '--width') a.width = Number(argv[++i]);
    else if (k === '--zoom') a.zoom = argv[++i];
    else if (k === '--toggle') a.toggle = argv[++i];
    else if (k === '--hover') (a.hover = a.hover || []).push(argv[++i]);
    else if (k === '--sort') a.sort = argv[++i];
    else if (k === '--screenshot') a.screenshot = argv[++i];
    else if (k === '--print') a.print = argv[++i];
    else a.file = k;
  }
  return a;
}

(async () => {
  const args = parseArgs(process.argv.slice(2));
  const browser = await chromium.launch({
    executablePath: process.env.FLEXID_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu'],
  });
  const result = { console: [], plots: [] };
  try {
    const page = await browser.newPage({ viewport: { width: args.width, height: 1000 } });
    page.on('console', (m) => { if (m.type() === 'error') result.console.push(m.text()); });
    page.on('pageerror', (e) => result.console.push(String(e)));
    await page.goto('file://' + path.resolve(args.file));
    await page.waitForLoadState('load');
    await page.waitForTimeout(200);

    const probe = await page.evaluate(() => {
      const out = { plots: [], min_text_px: Infinity, texts: 0 };
      const note = (px) => { if (px > 0) { out.min_text_px = Math.min(out.min_text_px, px); out.texts++; } };
      const live = new Map((window.flexidPlots || []).map((p) => [p.figure.id, p]));
      for (const fig of document.querySelectorAll('figure.plot')) {
        const p = { id: fig.id, rendering: 'none', series: 0, points: 0, scale: null };
        const canvas = fig.querySelector('canvas');
        if (canvas) {
          p.rendering = 'canvas';
          const scale = canvas.getBoundingClientRect().width / (canvas.width / devicePixelRatio);
          p.scale = scale;
          const lp = live.get(fig.id);
          if (lp) {
            const u = lp.uplot;
            p.mode = lp.mode;
            for (const a of u.axes) if (a.show !== false) note(a.font[2] * scale);
            const cols = lp.spec.columns;
            for (const s of lp.spec.series) {
              const xs = cols[s.x], ys = cols[s.y];
              let n = 0;
              for (let k = 0; k < xs.length; k++) if (xs[k] != null && ys[k] != null) n++;
              if (n > 0) p.series++;
              p.points += n;
            }
          }
          for (const el of fig.querySelectorAll('.u-legend th, .u-legend td, .plot-readout, .u-title')) {
            if (el.textContent.trim() && el.getClientRects().length) note(parseFloat(getComputedStyle(el).fontSize));
          }
        } else if (fig.querySelector('svg')) {
          p.rendering = 'svg';
          p.series = Number(fig.dataset.series || 0);
          p.points = fig.querySelectorAll('svg path').length;
          for (const t of fig.querySelectorAll('svg text')) {
            if (t.textContent.trim()) note(parseFloat(getComputedStyle(t).fontSize) * t.getScreenCTM().a);
          }
        }
        out.plots.push(p);
      }
      return out;
    });
    result.plots = probe.plots;
    result.min_text_px = probe.texts > 0 ? probe.min_text_px : null;

    const xRange = (id) => page.evaluate((pid) => {
      const p = window.flexidPlots.find((q) => q.figure.id === pid);
      return [p.uplot.scales.x.min, p.uplot.scales.x.max];
    }, id);
    if (args.zoom) {
      const over = page.locator('#' + args.zoom + ' .u-over');
      await over.scrollIntoViewIfNeeded();
      const box = await over.boundingBox();
      const before = await xRange(args.zoom);
      const y = box.y + box.height / 2;
      await page.mouse.move(box.x + box.width / 3, y);
      await page.mouse.down();
      await page.mouse.move(box.x + box.width / 2, y, { steps: 5 });
      await page.mouse.move(box.x + (2 * box.width) / 3, y, { steps: 5 });
      await page.mouse.up();
      const dragged = await xRange(args.zoom);
      await page.mouse.move(box.x + box.width / 2, y);
      await page.mouse.wheel(0, -200);
      await page.waitForTimeout(100);
      const wheeled = await xRange(args.zoom);
      await page.mouse.dblclick(box.x + box.width / 2, y);
      await page.waitForTimeout(100);
      const reset = await xRange(args.zoom);
      result.zoom = { before, dragged, wheeled, reset };
    }
    if (args.toggle) {
      const entry = page.locator('#' + args.toggle + ' .u-legend .u-series').nth(1);
      await entry.click();
      result.toggle = await page.evaluate((pid) => {
        const p = window.flexidPlots.find((q) => q.figure.id === pid);
        return { hidden: !p.uplot.series[1].show, label: p.uplot.series[1].label };
      }, args.toggle);
    }
    if (args.hover) {
      result.hover = {};
      for (const id of args.hover) {
        const over = page.locator('#' + id + ' .u-over');
        await over.scrollIntoViewIfNeeded();
        const box = await over.boundingBox();
        const target = await page.evaluate(([pid, w, h]) => {
          const p = window.flexidPlots.find((q) => q.figure.id === pid);
          if (p.mode !== 'xy') return { x: w / 2, y: h / 2 };
          const cols = p.spec.columns;
          for (const s of p.spec.series) {
            if (s.style !== 'points') continue;
            const xs = cols[s.x], ys = cols[s.y];
            for (let k = 0; k < xs.length; k++) {
              const x = p.uplot.valToPos(xs[k], 'x'), y = p.uplot.valToPos(ys[k], 'y');
              if (xs[k] != null && ys[k] != null && x >= 0 && x <= w && y >= 0 && y <= h) return { x, y };
            }
          }
          return { x: w / 2, y: h / 2 };
        }, [id, box.width, box.height]);
        await page.mouse.move(box.x + target.x, box.y + target.y, { steps: 3 });
        await page.waitForTimeout(50);
        result.hover[id] = await page.evaluate(([pid, tx]) => {
          const p = window.flexidPlots.find((q) => q.figure.id === pid);
          const fig = p.figure;
          if (p.mode === 'xy') return { readout: fig.querySelector('.plot-readout').textContent };
          const rows = Array.from(fig.querySelectorAll('.u-legend .u-series'));
          const value = (r) => (r.querySelector('.u-value') || {}).textContent || '';
          const sc = p.uplot.scales.x;
          return {
            x: value(rows[0]),
            expected_x: p.uplot.posToVal(tx, 'x'),
            x_span: sc.max - sc.min,
            values: rows.slice(1).map(value).filter((v) => v && v !== '—'),
          };
        }, [id, target.x]);
      }
    }
    if (args.sort) {
      const [table, col] = args.sort.split(':');
      const header = page.locator('#' + table + ' thead th').nth(Number(col));
      const cells = () => page.$$eval('#' + table + ' tbody tr', (rows, c) =>
        rows.map((r) => r.cells[c].textContent.trim()), Number(col));
      result.sort = { before: await cells() };
      await header.click();
      result.sort.first = await cells();
      await header.click();
      result.sort.second = await cells();
    }
    if (args.screenshot) await page.screenshot({ path: args.screenshot, fullPage: true });
    if (args.print) {
      // As Chromium lays a page out for A4 with its default margins: print media, 718 px of
      // printable width (210 mm - 2 x 0.4 in at 96 dpi) plus the body's 1em padding.
      await page.emulateMedia({ media: 'print' });
      await page.setViewportSize({ width: 750, height: 1000 });
      await page.waitForTimeout(300);
      result.print = await page.evaluate(() => ({
        widest_plot_px: Math.max(0, ...Array.from(document.querySelectorAll('figure.plot canvas'))
          .map((c) => c.getBoundingClientRect().width)),
        widest_table_px: Math.max(0, ...Array.from(document.querySelectorAll('table'))
          .map((t) => t.getBoundingClientRect().width)),
      }));
      await page.pdf({ path: args.print, format: 'A4', printBackground: true });
      const pdf = require('fs').readFileSync(args.print, 'latin1');
      result.print.pdf_pages = (pdf.match(/\/Type\s*\/Page[^s]/g) || []).length;
    }
  } finally {
    await browser.close();
  }
  process.stdout.write(JSON.stringify(result) + '\n');
})().catch((e) => {
  console.error('browser_check: ' + (e && e.stack ? e.stack : e));
  process.exit(1);
});

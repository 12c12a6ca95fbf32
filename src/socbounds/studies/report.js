(async function () {
  'use strict';
  const status = document.getElementById('status');
  const FONT = '11px system-ui, -apple-system, "Segoe UI", sans-serif';
  const LABEL_FONT = '12px system-ui, -apple-system, "Segoe UI", sans-serif';
  const DASHES = {dot: [2, 3], dash: [6, 4], dashdot: [6, 3, 2, 3], longdash: [10, 4]};

  async function gunzip(b64) {
    const packed = await fetch('data:application/octet-stream;base64,' + b64);
    const stream = packed.body.pipeThrough(new DecompressionStream('gzip'));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }
  function fmt(v) {
    if (v === null || v === undefined || Number.isNaN(v)) return '\u2013';
    return String(Number(Number(v).toPrecision(5)));
  }
  function tickValues(u, splits, axis, space, incr) {  // the decimals the increment has
    let d = 0;
    while (d < 12 && Math.abs(Math.round(incr * 10 ** d) - incr * 10 ** d) > 1e-6 * incr * 10 ** d) d++;
    return splits.map(v => (Math.abs(v) < 1e-9 * incr ? 0 : v).toFixed(d));
  }
  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function nearest(xs, v) {  // index of the value of sorted xs closest to v
    let lo = 0, hi = xs.length - 1;
    if (hi < 0) return -1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (xs[mid] < v) lo = mid; else hi = mid;
    }
    return Math.abs(xs[lo] - v) <= Math.abs(xs[hi] - v) ? lo : hi;
  }
  function nulled(v) {  // NaN (no value: a gap) as uPlot's null, which its scales skip
    for (let i = 0; i < v.length; i++) {
      if (Number.isNaN(v[i])) return Array.from(v, x => (Number.isNaN(x) ? null : x));
    }
    return v;
  }
  function lowerBound(xs, v) {
    let lo = 0, hi = xs.length;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (xs[mid] < v) lo = mid + 1; else hi = mid; }
    return lo;
  }

  // one x for the series of a panel: theirs when they share it, else the merged x with
  // gaps (null) where a series has no sample
  function align(drawn) {
    const xsets = [...new Set(drawn.map(d => d.x))];
    if (xsets.length === 1) return {x: xsets[0], col: (d, key) => d[key]};
    const n = xsets.reduce((s, x) => s + x.length, 0);
    const xs = new Float64Array(n), src = new Int32Array(n), at = new Int32Array(n);
    let k = 0;
    xsets.forEach((x, s) => { for (let i = 0; i < x.length; i++, k++) { xs[k] = x[i]; src[k] = s; at[k] = i; } });
    const order = Array.from({length: n}, (_, i) => i).sort((a, b) => xs[a] - xs[b] || a - b);
    const where = xsets.map(x => new Int32Array(x.length));
    const x = new Float64Array(n);
    order.forEach((o, j) => { x[j] = xs[o]; where[src[o]][at[o]] = j; });
    return {x, col: (d, key) => {
      const out = new Array(n).fill(null), w = where[xsets.indexOf(d.x)], v = d[key];
      for (let i = 0; i < v.length; i++) out[w[i]] = v[i];
      return out;
    }};
  }

  function drawFigure(fig) {
    const root = document.getElementById(fig.id);
    const state = {fig, root, charts: [], items: [], group: fig.group, active: null,
                   full: [0, 1], x: null, autoY: {}};
    root.classList.add('fig');
    if (fig.groups) {
      const bar = el('div', 'controls');
      const label = el('label', null, 'Show: ');
      const select = el('select');
      for (const g of fig.groups) {
        const o = el('option', null, g);
        o.value = g;
        select.appendChild(o);
      }
      select.value = state.group;
      select.addEventListener('change', () => { state.group = select.value; build(state); });
      label.appendChild(select);
      bar.appendChild(label);
      root.appendChild(bar);
      state.select = select;
    }
    state.holder = el('div', 'panels');
    state.tip = el('div', 'tip');
    root.appendChild(state.holder);
    root.appendChild(state.tip);
    build(state);
    let pending = null;
    window.addEventListener('resize', () => {
      clearTimeout(pending);
      pending = setTimeout(() => {
        const width = state.holder.clientWidth;
        for (const u of state.charts) u.setSize({width, height: u.height});
      }, 100);
    });
    return state;
  }

  function build(state) {
    const fig = state.fig;
    for (const u of state.charts) u.destroy();
    state.charts = [];
    state.items = [];
    state.holder.textContent = '';
    hideTip(state);
    const items = fig.data.filter(d => d.group === null || d.group === undefined ||
                                       d.group === state.group);
    const bars = items.filter(d => d.type === 'bar');
    state.cats = bars.length ? [...new Set(bars.flatMap(b => b.x))] : null;
    if (state.cats) {
      state.full = [-0.5, state.cats.length - 0.5];
    } else {
      let lo = Infinity, hi = -Infinity;
      for (const d of items) {
        if (d.x && d.x.length) { lo = Math.min(lo, d.x[0]); hi = Math.max(hi, d.x[d.x.length - 1]); }
      }
      if (!(lo < hi)) { lo = (Number.isFinite(lo) ? lo : 0) - 0.5; hi = lo + 1; }
      state.full = [lo, hi];
    }
    state.x = state.full.slice();
    fig.panels.forEach((p, k) => makeChart(state, p, items.filter(d => d.panel === p.key),
                                           k === fig.panels.length - 1));
  }

  function setX(state, min, max) {
    const [a, b] = state.full;
    const width = Math.min(max - min, b - a);
    if (!(width > 0)) return;
    if (min < a) { min = a; max = a + width; }
    if (max > b) { max = b; min = b - width; }
    state.x = [min, max];
    for (const u of state.charts) {
      if (u.scales.x.min !== min || u.scales.x.max !== max) u.setScale('x', {min, max});
    }
  }

  function zoomed(state) {
    const span = state.full[1] - state.full[0];
    return Math.abs(state.x[0] - state.full[0]) > 1e-9 * span ||
           Math.abs(state.x[1] - state.full[1]) > 1e-9 * span;
  }

  function makeChart(state, p, mine, last) {
    const fig = state.fig, cats = state.cats;
    const box = el('div', 'panel');
    const head = el('div', 'phead');
    head.appendChild(el('span', 'ptitle', p.title || ''));
    const legend = el('span', 'legend');
    head.appendChild(legend);
    box.appendChild(head);
    state.holder.appendChild(box);
    const chartIndex = state.charts.length;
    const drawn = mine.filter(d => d.type === 'line' || d.type === 'band');
    const markers = mine.filter(d => d.type === 'markers');
    const barItems = mine.filter(d => d.type === 'bar');
    const series = [{label: fig.x_label}], data = [], bands = [], meta = [];
    let xs;
    if (cats) {
      xs = cats.map((_, i) => i);
      data.push(xs);
      for (const b of barItems) {
        meta.push({item: b, series: [series.length]});
        series.push({label: b.name, scale: 'y', paths: () => null, points: {show: false}});
        data.push(cats.map(c => { const i = b.x.indexOf(c); return i < 0 ? null : b.y[i]; }));
      }
    } else {
      let col;
      if (drawn.length) {
        const a = align(drawn);
        xs = a.x; col = a.col;
      } else {  // markers only: their x, and the ends of the figure's x
        const all = [state.full[0], state.full[1]];
        for (const m of markers) for (const v of m.x) all.push(v);
        xs = Float64Array.from(all.sort((a, b) => a - b));
      }
      data.push(xs);
      const gaps = drawn.length > 1 && new Set(drawn.map(d => d.x)).size > 1;
      for (const d of drawn) {
        if (d.type === 'band') {
          const lo = series.length;
          for (const key of ['lower', 'upper']) {
            series.push({label: d.name + ' ' + key, scale: 'y', stroke: d.edge, width: 0.6,
                         spanGaps: gaps, points: {show: false}});
            data.push(nulled(col(d, key)));
          }
          bands.push({series: [lo + 1, lo], fill: d.fill});
          meta.push({item: d, series: [lo, lo + 1]});
        } else {
          meta.push({item: d, series: [series.length]});
          series.push({label: d.label, scale: 'y', stroke: d.color, width: d.width,
                       dash: DASHES[d.dash] || undefined, spanGaps: gaps,
                       paths: d.points ? () => null : undefined,
                       points: d.points || xs.length === 1  // one sample: a dot, not nothing
                         ? {show: true, size: 5, fill: d.color, stroke: d.color}
                         : {show: false}});
          data.push(nulled(col(d, 'y')));
        }
      }
      if (series.length === 1) {  // a panel of markers only: an empty series keeps the y scale
        series.push({label: '', scale: 'y', paths: () => null, points: {show: false}});
        data.push(new Array(xs.length).fill(null));
      }
    }
    for (const m of markers) {
      const yi = p.categories ? p.categories.indexOf(String(m.y)) : Number(m.y);
      meta.push({item: m, markerY: yi, hidden: false});
    }
    const yRange = (u, lo, hi) => {
      if (p.categories) return [-0.5, p.categories.length - 0.5];
      if (p.y_range && !state.autoY[p.key]) return p.y_range;
      if (barItems.length) { lo = Math.min(0, lo === null ? 0 : lo); hi = Math.max(0, hi === null ? 1 : hi); }
      if (lo === null || hi === null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [0, 1];
      if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) {
        const pad = Math.abs(hi) * 0.05 || 0.5;
        return [lo - pad, hi + pad];
      }
      const pad = 0.05 * (hi - lo);
      return [lo - pad, hi + pad];
    };
    let init = true;
    const grid = {stroke: '#ececec', width: 1};
    const ticks = {stroke: '#bbb', width: 1, size: 4};
    const xAxis = {scale: 'x', font: FONT, labelFont: LABEL_FONT, grid, ticks, stroke: '#333',
                   size: last ? 30 : 4, gap: 3};
    if (last) { xAxis.label = fig.x_label; xAxis.labelSize = 18; xAxis.values = tickValues; }
    else xAxis.values = (u, splits) => splits.map(() => '');
    if (cats) {
      xAxis.splits = () => cats.map((_, i) => i);
      if (last) xAxis.values = (u, splits) => splits.map(i => cats[i] === undefined ? '' : cats[i]);
      xAxis.grid = {show: false};
    } else if (fig.x_dtick) {
      xAxis.incrs = [1, 2, 5, 10, 20, 50, 100].map(f => f * fig.x_dtick);
    }
    const yAxis = {scale: 'y', font: FONT, labelFont: LABEL_FONT, grid, ticks, stroke: '#333',
                   size: fig.left - 18, label: p.y_label, labelSize: 18, gap: 3,
                   values: tickValues};
    if (p.categories) {
      yAxis.splits = () => p.categories.map((_, i) => i);
      yAxis.values = (u, splits) => splits.map(i => p.ticks[i] === undefined ? '' : p.ticks[i]);
    }
    const opts = {
      width: state.holder.clientWidth || 1000,
      height: p.height + (last ? 52 : 8),
      padding: [6, 16, 0, 0],
      legend: {show: false},
      series, bands, axes: [xAxis, yAxis],
      scales: {
        x: {time: false, range: (u, a, b) => {
          if (init || a === null || b === null) return state.full.slice();
          return a < b ? [a, b] : [a - 0.5, b + 0.5];
        }},
        y: {range: yRange},
      },
      cursor: {
        y: false,
        sync: {key: fig.id, setSeries: false, filters: {pub: type => type === 'mousemove'}},
        drag: {x: !cats, y: false, setScale: true, dist: 4},
        points: cats ? {fill: 'rgba(0,0,0,0)', stroke: 'rgba(0,0,0,0)'} : {size: 6},
        bind: {
          dblclick: () => e => {
            if (e.button !== 0 || cats) return null;
            if (zoomed(state)) setX(state, state.full[0], state.full[1]);
            else if (p.y_range) {  // at full x: toggle the fitted axis and autoscale
              state.autoY[p.key] = !state.autoY[p.key];
              const u = state.charts[chartIndex];
              u.setScale('x', {min: u.scales.x.min, max: u.scales.x.max});
            }
            return null;
          },
        },
      },
      hooks: {
        ready: [() => { init = false; }],
        setScale: [(u, key) => {
          if (key !== 'x' || init) return;
          const {min, max} = u.scales.x;
          if (state.x && min === state.x[0] && max === state.x[1]) return;
          setX(state, min, max);
        }],
        drawAxes: [u => drawHlines(u, p)],
        draw: [u => { drawBars(u, meta, cats); drawMarkers(u, meta); }],
        setCursor: [u => hover(state, u, meta, p)],
      },
    };
    const u = new uPlot(opts, data, box);
    state.charts.push(u);
    for (const m of meta) state.items.push({...m.item, chart: chartIndex, series: m.series,
                                            markerY: m.markerY});
    u.over.addEventListener('mouseenter', () => { state.active = u; });
    u.over.addEventListener('mouseleave', () => { if (state.active === u) state.active = null; hideTip(state); });
    if (!cats) {
      u.over.addEventListener('wheel', e => {
        e.preventDefault();
        const r = u.over.getBoundingClientRect();
        const frac = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width));
        const at = u.posToVal(e.clientX - r.left, 'x');
        const width = (u.scales.x.max - u.scales.x.min) * (e.deltaY < 0 ? 0.8 : 1.25);
        setX(state, at - frac * width, at - frac * width + width);
      }, {passive: false});
    }
    // the legend: one entry per name, a click shows or hides it
    const seen = new Set();
    for (const m of meta) {
      const d = m.item;
      if (d.legend === false || seen.has(d.name)) continue;
      seen.add(d.name);
      const entry = el('span', 'entry');
      const swatch = el('i', 'sw-' + d.type);
      swatch.style.setProperty('--c', d.type === 'band' ? d.fill : d.color);
      if (d.type === 'band') swatch.style.borderColor = d.edge;
      entry.appendChild(swatch);
      entry.appendChild(document.createTextNode(d.name));
      entry.title = 'click: show or hide';
      entry.addEventListener('click', () => {
        const off = entry.classList.toggle('off');
        for (const n of meta) {
          if (n.item.name !== d.name) continue;
          n.hidden = off;
          for (const s of n.series || []) u.setSeries(s, {show: !off});
        }
        u.redraw(false);
      });
      legend.appendChild(entry);
    }
  }

  function drawHlines(u, p) {
    if (!p.hlines.length) return;
    const ctx = u.ctx, b = u.bbox, r = devicePixelRatio || 1;
    ctx.save();
    for (const h of p.hlines) {
      const y = Math.round(u.valToPos(h.y, 'y', true));
      if (y < b.top || y > b.top + b.height) continue;
      ctx.strokeStyle = h.color;
      ctx.lineWidth = r;
      ctx.setLineDash((DASHES[h.dash] || []).map(v => v * r));
      ctx.beginPath();
      ctx.moveTo(b.left, y);
      ctx.lineTo(b.left + b.width, y);
      ctx.stroke();
    }
    ctx.restore();
  }

  function drawBars(u, meta, cats) {
    const shown = meta.filter(m => m.item.type === 'bar' && !m.hidden);
    if (!cats || !shown.length) return;
    const ctx = u.ctx, r = devicePixelRatio || 1, w = 0.8 / shown.length;
    ctx.save();
    ctx.font = (11 * r) + 'px system-ui, sans-serif';
    ctx.textAlign = 'center';
    const y0 = u.valToPos(0, 'y', true);
    shown.forEach((m, j) => {
      ctx.fillStyle = m.item.color;
      const values = u.data[m.series[0]];
      values.forEach((v, i) => {
        if (v === null || v === undefined || Number.isNaN(v)) return;
        const c = i + (j - (shown.length - 1) / 2) * w;
        const x0 = u.valToPos(c - w / 2, 'x', true), x1 = u.valToPos(c + w / 2, 'x', true);
        const y1 = u.valToPos(v, 'y', true);
        ctx.fillRect(x0 + r, Math.min(y0, y1), Math.max(1, x1 - x0 - 2 * r), Math.abs(y1 - y0));
        const text = m.item.text && m.item.text[m.item.x.indexOf(cats[i])];
        if (text) {
          ctx.fillStyle = '#222';
          ctx.fillText(text, (x0 + x1) / 2, Math.min(y0, y1) - 3 * r);
          ctx.fillStyle = m.item.color;
        }
      });
    });
    ctx.restore();
  }

  function drawMarkers(u, meta) {
    const ctx = u.ctx, b = u.bbox, r = devicePixelRatio || 1;
    const {min, max} = u.scales.x;
    ctx.save();
    ctx.beginPath();
    ctx.rect(b.left, b.top, b.width, b.height);
    ctx.clip();
    for (const m of meta) {
      if (m.item.type !== 'markers' || m.hidden) continue;
      const xs = m.item.x, y = u.valToPos(m.markerY, 'y', true);
      ctx.strokeStyle = m.item.color;
      ctx.fillStyle = m.item.color;
      ctx.lineWidth = 2 * r;
      ctx.beginPath();
      const tick = m.item.symbol.startsWith('line-ns');
      for (let i = lowerBound(xs, min); i < xs.length && xs[i] <= max; i++) {
        const x = u.valToPos(xs[i], 'x', true);
        if (tick) { ctx.moveTo(x, y - 6 * r); ctx.lineTo(x, y + 6 * r); }
        else { ctx.moveTo(x + 4 * r, y); ctx.arc(x, y, 4 * r, 0, 2 * Math.PI); }
      }
      if (tick) ctx.stroke(); else ctx.fill();
    }
    ctx.restore();
  }

  function hitMarker(u, meta, left, top) {
    let best = null, bestD = Infinity;
    const row = Math.max(8, Math.abs(u.valToPos(0, 'y') - u.valToPos(1, 'y')) / 2);
    for (const m of meta) {
      if (m.item.type !== 'markers' || m.hidden) continue;
      const xs = m.item.x, i = nearest(xs, u.posToVal(left, 'x'));
      if (i < 0) continue;
      const dx = Math.abs(u.valToPos(xs[i], 'x') - left);
      const dy = Math.abs(u.valToPos(m.markerY, 'y') - top);
      if (dx > 6 || dy > row) continue;
      const dist = dx + 0.1 * dy;
      if (dist < bestD) { bestD = dist; best = {m, i}; }
    }
    return best;
  }

  function hideTip(state) {
    state.tip.textContent = '';
    state.tip.style.display = 'none';
  }

  function hover(state, u, meta, p) {
    if (u !== state.active) return;
    const {left, top, idx} = u.cursor;
    if (left === null || left < 0 || top < 0) { hideTip(state); return; }
    const lines = [];
    const hit = hitMarker(u, meta, left, top);
    if (hit) {
      const d = hit.m.item;
      lines.push(['b', d.name], ['', d.meaning],
                 ['', d.span.replace('{count}', String(d.counts[hit.i]))
                             .replace('{x}', fmt(d.x[hit.i]))]);
    }
    if (idx !== null && idx !== undefined) {
      const values = [];
      for (const m of meta) {
        const d = m.item;
        if (m.hidden || !m.series) continue;
        if (d.type === 'band') {
          values.push(d.name + ' \u2014 lower: ' + fmt(u.data[m.series[0]][idx]) +
                      ', upper: ' + fmt(u.data[m.series[1]][idx]));
        } else {
          const v = u.data[m.series[0]][idx];
          if (v === null || v === undefined) continue;
          values.push((d.label || d.name) + ': ' + fmt(v));
        }
      }
      if (values.length) {
        const x = u.data[0][idx];
        lines.push(['x', state.cats ? String(state.cats[x]) :
                    fmt(x) + (state.fig.x_unit ? ' ' + state.fig.x_unit : '')]);
        for (const v of values) lines.push(['', v]);
      }
    }
    if (!lines.length) { hideTip(state); return; }
    const tip = state.tip;
    tip.textContent = '';
    for (const [kind, text] of lines) tip.appendChild(el(kind === 'b' ? 'b' : 'div', kind === 'x' ? 'tx' : null, text));
    tip.style.display = 'block';
    const o = u.over.getBoundingClientRect(), rr = state.root.getBoundingClientRect();
    let x = o.left - rr.left + left + 14, y = o.top - rr.top + top + 14;
    if (x + tip.offsetWidth > rr.width) x = o.left - rr.left + left - tip.offsetWidth - 14;
    tip.style.left = Math.max(0, x) + 'px';
    tip.style.top = y + 'px';
  }

  try {
    if (typeof DecompressionStream === 'undefined') {
      throw new Error('this browser has no DecompressionStream (needs Chrome 80, ' +
                      'Firefox 113, Safari 16.4 or newer)');
    }
    if (typeof uPlot === 'undefined') throw new Error('uPlot did not load');
    const payload = JSON.parse(document.getElementById('payload').textContent);
    const buffer = (await gunzip(payload.blob)).buffer;
    const arrays = {};
    for (const [name, [dtype, offset, length]] of Object.entries(payload.arrays)) {
      arrays[name] = dtype === 'f8' ? new Float64Array(buffer, offset, length)
                                    : new Float32Array(buffer, offset, length);
    }
    function resolve(value) {
      if (Array.isArray(value)) return value.map(resolve);
      if (value && typeof value === 'object') {
        if (typeof value.$ref === 'string') return arrays[value.$ref];
        const out = {};
        for (const [k, v] of Object.entries(value)) out[k] = resolve(v);
        return out;
      }
      return value;
    }
    const figures = payload.figures.map(f => drawFigure(resolve(f)));
    await Promise.resolve();  // uPlot draws in a microtask queued when it is made
    status.remove();
    // ready once the page with its plots has been painted: the frame after the next one
    await new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)));
    const report = {ready: true, figures: figures.length, ms: performance.now()};
    // the charts, for tests and the console (not enumerable: the state stays plain data)
    Object.defineProperty(report, 'charts', {value: figures, enumerable: false});
    window.socboundsReport = report;
  } catch (err) {
    status.textContent = 'The plots could not be drawn: ' + err.message;
    status.className = 'error';
    window.socboundsReport = {ready: false, error: String(err)};
    throw err;
  }
})();

"use strict";
// The report's figures, drawn as SVG from the page's own data (analysis/charts.py says what a chart holds): no
// library, no request. Every <figure data-chart="K"> gets the chart K of the JSON in #charts-data; each series is
// a <g data-id="..."> of its markers or its path, named as the matplotlib figure's artist (`brachiate figures`).
(function () {
  const { SVG, viridis } = window.brachiateSvg;  // svgkit.js
  const TAB10 = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
                 "#17becf"];
  const SUP = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };
  let clips = 0;

  function colour(c) {  // matplotlib's names: "C0".."C9", a grey level "0.6", "k"; else as given
    if (c === undefined || c === null) return TAB10[0];
    if (/^C\d$/.test(c)) return TAB10[Number(c[1])];
    if (c === "k") return "#000";
    if (/^[01](\.\d+)?$/.test(c)) { const v = Math.round(255 * Number(c)); return `rgb(${v},${v},${v})`; }
    return c;
  }
  function el(tag, attrs, parent, text) {
    const e = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  const finite = v => v !== null && Number.isFinite(v);

  function extent(values, log, pad) {
    const f = values.filter(v => finite(v) && (!log || v > 0));
    let lo = f.length ? Math.min(...f) : (log ? 1 : 0), hi = f.length ? Math.max(...f) : (log ? 10 : 1);
    if (log) {
      if (hi / lo < 1.0001) { lo /= 2; hi *= 2; }
      const p = Math.pow(hi / lo, 0.04);
      return [lo / p, hi * p];
    }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { lo -= 0.5; hi += 0.5; }
    const p = (hi - lo) * (pad === undefined ? 0.05 : pad);
    return [lo - p, hi + p];
  }
  function linearTicks(lo, hi, n) {
    const step0 = (hi - lo) / n, mag = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 2.5, 5, 10].map(m => m * mag).find(s => s >= step0);
    const out = [];
    for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step) out.push(Math.abs(v) < 1e-12 * step ? 0 : v);
    return out.map(v => [v, String(Number(v.toPrecision(6)))]);
  }
  function logTicks(lo, hi) {
    const a = Math.floor(Math.log10(lo)), b = Math.ceil(Math.log10(hi)), out = [];
    const every = Math.max(1, Math.ceil((b - a) / 6));
    for (let k = a; k <= b; k += every) {
      const v = Math.pow(10, k);
      const label = k >= -3 && k <= 4 ? String(Number(v.toPrecision(3))) : "10" + String(k).split("").map(ch => SUP[ch]).join("");
      if (v >= lo * 0.999 && v <= hi * 1.001) out.push([v, label]);
      if (b - a <= 2) for (const m of [2, 5]) { const w = m * v; if (w >= lo && w <= hi) out.push([w, String(Number(w.toPrecision(3)))]); }
    }
    return out.length >= 2 ? out : linearTicks(lo, hi, 4);
  }

  function marker(g, kind, x, y, r, fill) {
    const k = kind || "o";
    if (k === "o") return el("circle", { cx: x, cy: y, r, fill }, g);
    if (k === "s") return el("rect", { x: x - r, y: y - r, width: 2 * r, height: 2 * r, fill }, g);
    if (k === "x") {
      return el("path", { d: `M${x - r},${y - r}L${x + r},${y + r}M${x - r},${y + r}L${x + r},${y - r}`, stroke: fill,
                          "stroke-width": 1.6, fill: "none" }, g);
    }
    let pts;
    if (k === "^") pts = [[0, -1.2], [1.05, 0.6], [-1.05, 0.6]];
    else if (k === "v") pts = [[0, 1.2], [1.05, -0.6], [-1.05, -0.6]];
    else pts = Array.from({ length: 10 }, (_, i) => {  // "*": a five-pointed star
      const a = Math.PI * i / 5 - Math.PI / 2, s = i % 2 ? 0.45 : 1.2;
      return [s * Math.cos(a), s * Math.sin(a)];
    });
    return el("polygon", { points: pts.map(([u, v]) => `${x + r * u},${y + r * v}`).join(" "), fill,
                           stroke: k === "*" ? "#000" : "none", "stroke-width": 0.5 }, g);
  }

  function wrap(text, most) {  // lines of at most `most` characters, broken between words
    return String(text).split("\n").flatMap(line => {
      const out = [];
      for (const word of line.split(" ")) {
        if (out.length && (out[out.length - 1] + " " + word).length <= most) out[out.length - 1] += " " + word;
        else out.push(word);
      }
      return out;
    });
  }
  function lines(parent, text, x, y, attrs, size, most) {
    const t = el("text", { x, y, "font-size": size || 11, ...attrs }, parent);
    wrap(text, most || 200).forEach((line, i) => el("tspan", { x, dy: i ? "1.25em" : 0 }, t, line));
    return t;
  }

  function legendItems(panel) {
    return panel.series.filter(s => s.label).map(s => ({ label: s.label, color: s.color, kind: s.kind, marker: s.marker,
                                                          dash: s.dash }));
  }
  function drawLegend(g, items, x, y, horizontal) {
    let at = 0;
    items.forEach((it, i) => {
      const gx = horizontal ? x + at : x, gy = horizontal ? y : y + 15 * i;
      if (it.kind === "points") marker(g, it.marker, gx + 9, gy - 4, 4, colour(it.color));
      else el("line", { x1: gx, x2: gx + 18, y1: gy - 4, y2: gy - 4, stroke: colour(it.color), "stroke-width": 2,
                        "stroke-dasharray": it.dash ? "5 3" : "none" }, g);
      el("text", { x: gx + 23, y: gy, "font-size": 11 }, g, it.label);
      at += 40 + 6.5 * it.label.length;
    });
  }

  function drawPanel(svg, panel, box, layout) {  // layout: notes `beside` the axes or under them; `left` margin
    const notes = [panel.note, panel.legend ? legendItems(panel) : null];
    const legend = notes[1] && notes[1].length ? notes[1] : null;
    const noteLines = panel.note ? wrap(panel.note, 200).length : 0;
    const right = (layout.beside && (panel.note || legend) ? 175 : 14) + (panel.colorbar ? 58 : 0);
    const below = layout.beside ? 0 : (legend ? 15 * legend.length + 4 : 0) + (noteLines ? 14 * noteLines + 4 : 0);
    const m = { l: layout.left || (panel.ylabel ? 64 : 48), r: right, t: panel.title ? 24 : 10, b: (panel.xlabel ? 44 : 28) + below };
    let pw = box.w - m.l - m.r, ph = box.h - m.t - m.b;
    const xlog = panel.xscale === "log", ylog = panel.yscale === "log";
    const xs = [], ys = [];
    for (const s of panel.series) {
      if (s.kind !== "hline") xs.push(...s.x);
      if (s.kind !== "vline") ys.push(...s.y);
    }
    let [x0, x1] = panel.xlim || extent(xs, xlog);
    let [y0, y1] = panel.ylim || extent(ys, ylog);
    const fx = v => xlog ? Math.log10(v) : v, fy = v => ylog ? Math.log10(v) : v;
    let ox = 0, oy = 0;
    if (panel.equal) {  // one metre is as long across as up
      const s = Math.min(pw / (x1 - x0), ph / (y1 - y0));
      ox = (pw - s * (x1 - x0)) / 2; oy = (ph - s * (y1 - y0)) / 2;
      pw = s * (x1 - x0); ph = s * (y1 - y0);
    }
    const left = box.x + m.l + ox, top = box.y + m.t + oy;
    const X = v => left + (fx(v) - fx(x0)) / (fx(x1) - fx(x0)) * pw;
    const Y = v => top + ph - (fy(v) - fy(y0)) / (fy(y1) - fy(y0)) * ph;
    const g = el("g", { class: "panel" }, svg);
    el("rect", { x: left, y: top, width: pw, height: ph, fill: "#fff", stroke: "#333", "stroke-width": 0.8 }, g);
    const axis = el("g", { "font-size": 11, fill: "#222" }, g);
    for (const [v, label] of (xlog ? logTicks(x0, x1) : linearTicks(x0, x1, Math.max(5, Math.round(pw / 90))))) {
      el("line", { x1: X(v), x2: X(v), y1: top + ph, y2: top + ph + 4, stroke: "#333" }, axis);
      el("text", { x: X(v), y: top + ph + 16, "text-anchor": "middle" }, axis, label);
    }
    for (const [v, label] of (ylog ? logTicks(y0, y1) : linearTicks(y0, y1, Math.max(2, Math.round(ph / 55))))) {
      el("line", { x1: left - 4, x2: left, y1: Y(v), y2: Y(v), stroke: "#333" }, axis);
      el("text", { x: left - 6, y: Y(v) + 4, "text-anchor": "end" }, axis, label);
    }
    if (panel.title) el("text", { x: left + pw / 2, y: box.y + 16, "text-anchor": "middle", "font-size": 12.5 }, g, panel.title);
    if (panel.xlabel) el("text", { x: left + pw / 2, y: top + ph + 34, "text-anchor": "middle", "font-size": 12 }, g, panel.xlabel);
    if (panel.ylabel) {
      const cy = top + ph / 2, cx = box.x + 14;
      el("text", { x: cx, y: cy, "text-anchor": "middle", "font-size": 12, transform: `rotate(-90 ${cx} ${cy})` }, g, panel.ylabel);
    }
    const clip = `brachiate-chart-clip-${++clips}`;
    el("rect", { x: left, y: top, width: pw, height: ph }, el("clipPath", { id: clip }, g));
    const cs = panel.series.flatMap(s => (s.c || []).filter(finite));
    const clo = cs.length ? Math.min(...cs) : 0, chi = cs.length ? Math.max(...cs) : 1;
    for (const s of panel.series) {
      const sg = el("g", { "data-id": s.id || "", "data-kind": s.kind }, g);
      const stroke = colour(s.color), width = s.width || 1.5, dash = s.dash ? "5 3" : "none";
      if (s.kind === "hline") {
        for (const v of s.y) el("line", { x1: left, x2: left + pw, y1: Y(v), y2: Y(v), stroke, "stroke-width": width, "stroke-dasharray": dash }, sg);
        continue;
      }
      if (s.kind === "vline") {
        for (const v of s.x) el("line", { x1: X(v), x2: X(v), y1: top, y2: top + ph, stroke, "stroke-width": width, "stroke-dasharray": dash }, sg);
        continue;
      }
      const pts = s.x.map((x, i) => [x, s.edge === "top" && !finite(s.y[i]) ? y1 : s.y[i], s.c ? s.c[i] : null])
        .filter(([x, y]) => finite(x) && finite(y) && (!xlog || x > 0) && (!ylog || y > 0));
      if (s.kind === "line") {
        const d = pts.map(([x, y], i) => `${i ? "L" : "M"}${X(x).toFixed(2)},${Y(y).toFixed(2)}`).join("");
        if (d) el("path", { d, fill: "none", stroke, "stroke-width": width, "stroke-dasharray": dash, "clip-path": `url(#${clip})` }, sg);
        if (s.marker) for (const [x, y] of pts) marker(sg, s.marker, X(x), Y(y), s.size || 2, stroke);
      } else {
        const r = s.size || 3;
        for (const [x, y, c] of pts) {
          const fill = c !== null && finite(c) ? viridis(chi > clo ? (c - clo) / (chi - clo) : 0.5) : stroke;
          marker(sg, s.marker, X(x), Y(y), r, fill);
        }
      }
    }
    if (panel.colorbar) {
      const bx = left + pw + 14, cb = el("g", { "data-id": "colorbar" }, g);
      for (let i = 0; i < 24; i++) el("rect", { x: bx, y: top + ph * (1 - (i + 1) / 24), width: 11, height: ph / 24 + 0.5, fill: viridis(i / 23) }, cb);
      el("text", { x: bx + 14, y: top + 9, "font-size": 10.5 }, cb, String(Number(chi.toPrecision(4))));
      el("text", { x: bx + 14, y: top + ph, "font-size": 10.5 }, cb, String(Number(clo.toPrecision(4))));
      const cx = bx + 30, cy = top + ph / 2;
      el("text", { x: cx, y: cy, "text-anchor": "middle", "font-size": 11, transform: `rotate(90 ${cx} ${cy})` }, cb, panel.colorbar);
    }
    const nx = layout.beside ? left + pw + (panel.colorbar ? 72 : 12) : left;
    const nyBase = layout.beside ? top + 12 : top + ph + (panel.xlabel ? 52 : 34);
    let ny = nyBase;
    if (legend) {
      drawLegend(el("g", { class: "legend" }, g), legend, nx, ny, false);
      ny += 15 * legend.length + 6;
    }
    if (panel.note) lines(el("g", { class: "note", fill: "#333" }, g), panel.note, nx, ny + 2, {}, 10.5, layout.beside ? 28 : 200);
  }

  function draw(figure, chart) {
    const svg = el("svg", { width: chart.width, height: chart.height, viewBox: `0 0 ${chart.width} ${chart.height}`,
                            role: "img", "font-family": "DejaVu Sans, sans-serif" });
    figure.insertBefore(svg, figure.firstChild);
    el("rect", { width: chart.width, height: chart.height, fill: "#fff" }, svg);
    const head = chart.title ? 28 : 0, foot = chart.legend ? 26 : 0;
    if (chart.title) el("text", { x: chart.width / 2, y: 18, "text-anchor": "middle", "font-size": 13.5 }, svg, chart.title);
    const cols = chart.cols || 1, spans = chart.panels.map(p => Math.min(cols, p.span || 1));
    const rows = [];
    let row = [], used = 0;
    chart.panels.forEach((p, i) => {
      if (used + spans[i] > cols) { rows.push(row); row = []; used = 0; }
      row.push([p, used, spans[i]]); used += spans[i];
    });
    if (row.length) rows.push(row);
    const cw = chart.width / cols, ch = (chart.height - head - foot) / rows.length;
    // one panel: its notes and legend beside it; several: under each, every panel's y axis at one margin
    const layout = { beside: cols === 1, left: cols > 1 && chart.panels.some(p => p.ylabel) ? 64 : 0 };
    rows.forEach((r, k) => r.forEach(([p, at, span]) =>
      drawPanel(svg, p, { x: at * cw, y: head + k * ch, w: span * cw, h: ch }, layout)));
    if (chart.legend) {
      const items = chart.legend.map(it => ({ ...it, kind: "line" }));
      const widthOf = items.reduce((a, it) => a + 40 + 6.5 * it.label.length, 0);
      drawLegend(el("g", { class: "legend" }, svg), items, (chart.width - widthOf) / 2, chart.height - 9, true);
    }
    return svg;
  }

  const data = document.getElementById("charts-data");
  if (!data) return;
  const charts = JSON.parse(data.textContent);
  for (const figure of document.querySelectorAll("figure[data-chart]")) draw(figure, charts[figure.dataset.chart]);
  window.brachiateCharts = { charts, draw };
})();

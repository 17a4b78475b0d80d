"use strict";
// The linked scatter of brachiate (docs/explore.md): every individual in (D, eta) and (D, P), coloured by
// generation; a click shows that brachiator: its motion, torque curves, grab states, genome. It loads
// nothing: a brachiator comes from the page's own data (report.html, a notebook) or from the explorer's API.
(function () {
  if (window.brachiateLinked) return;
  const { SVG, VIRIDIS, viridis: colour } = window.brachiateSvg;  // svgkit.js
  let clips = 0;

  function num(v) {
    if (v === "inf") return Infinity;
    if (v === "-inf") return -Infinity;
    if (v === null || v === "nan") return NaN;
    return v;
  }
  function el(tag, attrs, parent, text) {
    const e = tag.startsWith("svg:") ? document.createElementNS(SVG, tag.slice(4)) : document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function bytes(b64) {
    const s = atob(b64), out = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out.buffer;
  }
  function fmt(v, nd) {
    v = num(v);
    if (typeof v === "string") return v;
    if (!Number.isFinite(v)) return Number.isNaN(v) ? "nan" : (v > 0 ? "inf" : "-inf");
    return v.toFixed(nd === undefined ? 3 : nd);
  }
  function range(values, pad) {
    const f = values.filter(Number.isFinite);
    let lo = f.length ? Math.min(...f) : 0, hi = f.length ? Math.max(...f) : 1;
    if (lo > 0 && lo < 0.2 * hi) lo = 0;
    if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
    const p = (hi - lo) * (pad || 0.04);
    return [lo - p, hi + p];
  }
  function ticks(lo, hi, n, whole) {
    const step0 = (hi - lo) / (n || 5), mag = Math.pow(10, Math.floor(Math.log10(step0)));
    let step = [1, 2, 5, 10].map(m => m * mag).find(s => s >= step0);
    if (whole) step = Math.max(1, Math.round(step));
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Math.abs(v) < 1e-12 ? 0 : v);
    return out;
  }

  // An SVG plot: axes with ticks and labels, and X/Y mapping data to pixels.
  function plot(parent, cls, w, h, xr, yr, xlabel, ylabel, wholeX) {
    const m = { l: 52, r: 10, t: 14, b: 36 };
    const svg = el("svg:svg", { class: cls, viewBox: `0 0 ${w} ${h}`, width: w, height: h }, parent);
    const X = x => m.l + (x - xr[0]) / (xr[1] - xr[0]) * (w - m.l - m.r);
    const Y = y => h - m.b - (y - yr[0]) / (yr[1] - yr[0]) * (h - m.t - m.b);
    const axes = el("svg:g", { class: "bl-axes" }, svg);
    el("svg:rect", { x: m.l, y: m.t, width: w - m.l - m.r, height: h - m.t - m.b, class: "bl-frame" }, axes);
    for (const v of ticks(xr[0], xr[1], 6, wholeX)) {
      el("svg:line", { x1: X(v), x2: X(v), y1: h - m.b, y2: h - m.b + 4 }, axes);
      el("svg:text", { x: X(v), y: h - m.b + 15, "text-anchor": "middle" }, axes, String(+v.toPrecision(4)));
    }
    for (const v of ticks(yr[0], yr[1], 5)) {
      el("svg:line", { x1: m.l - 4, x2: m.l, y1: Y(v), y2: Y(v) }, axes);
      el("svg:text", { x: m.l - 6, y: Y(v) + 4, "text-anchor": "end" }, axes, String(+v.toPrecision(4)));
    }
    const clip = `bl-clip-${++clips}`;
    el("svg:rect", { x: m.l, y: m.t - 8, width: w - m.l - m.r, height: h - m.t - m.b + 8 },
       el("svg:clipPath", { id: clip }, svg));
    const body = el("svg:g", { "clip-path": `url(#${clip})` }, svg);
    el("svg:text", { x: (m.l + w - m.r) / 2, y: h - 4, "text-anchor": "middle", class: "bl-label" }, axes, xlabel);
    el("svg:text", { x: 12, y: (m.t + h - m.b) / 2, "text-anchor": "middle", class: "bl-label",
                     transform: `rotate(-90 12 ${(m.t + h - m.b) / 2})` }, axes, ylabel);
    const Xinv = px => xr[0] + (px - m.l) / (w - m.l - m.r) * (xr[1] - xr[0]);
    const Yinv = py => yr[0] + (h - m.b - py) / (h - m.t - m.b) * (yr[1] - yr[0]);
    return { svg, body, X, Y, Xinv, Yinv, m, w, h, top: m.t };
  }

  function decode(b) {
    const tr = b.trajectory;
    return {
      n: tr.n, t: new Float32Array(bytes(tr.t)), swing: new Int16Array(bytes(tr.swing)),
      phi_s: Array.from(new Int16Array(bytes(tr.phi_s)), v => v / tr.scale),
      theta: Array.from(new Int16Array(bytes(tr.theta)), v => v / tr.scale),
      phi_f: Array.from(new Int16Array(bytes(tr.phi_f)), v => v / tr.scale),
    };
  }

  function mount(uid) {
    const root = document.getElementById(uid);
    let data = JSON.parse(document.getElementById(uid + "-data").textContent);
    const api = data.api || null;
    const state = { selected: null, shown: null, generation: data.last_generation, upTo: true, frame: 0,
                    time: 0, playing: false, last: null, version: data.version || null, status: "" };
    const view = { state, select, data: () => data, scatters: () => scatters, brushRows: () => picked.slice() };
    window.brachiateLinked.views[uid] = view;

    el("div", { class: "bl-notice" }, root, data.notice || "");
    const status = el("div", { class: "bl-status", role: "status" }, root, "");
    const controls = el("div", { class: "bl-controls" }, root);
    el("span", {}, controls, "generation ");
    const slider = el("input", { type: "range", class: "bl-gen", min: 0, step: 1 }, controls);
    const genLabel = el("span", { class: "bl-genlabel" }, controls);
    const uptoLabel = el("label", {}, controls);
    const upto = el("input", { type: "checkbox", class: "bl-upto", checked: "" }, uptoLabel);
    uptoLabel.appendChild(document.createTextNode(" and the generations before it"));
    const fitLabel = el("label", {}, controls);
    const fitBox = el("input", { type: "checkbox", class: "bl-fit" }, fitLabel);
    fitLabel.appendChild(document.createTextNode(" scale to the reference front"));
    fitBox.addEventListener("change", () => { state.fitReference = fitBox.checked; drawScatters(); });
    if (!data.reference) fitLabel.style.display = "none";
    const legend = el("span", { class: "bl-legend" }, controls);
    const hover = el("div", { class: "bl-hover" }, root, "\u00a0");
    const views = el("div", { class: "bl-views" }, root);
    const selection = el("div", { class: "bl-selection" }, root);
    el("p", { class: "bl-hint" }, selection, "Drag over a region of either plot to list the brachiators in it.");
    let picked = [];
    const detail = el("div", { class: "bl-detail" }, root);
    el("p", { class: "bl-hint" }, detail, "Click a point to see that brachiator.");
    let scatters = [];
    state.fitReference = false;

    function drawScatters() {
      views.textContent = "";
      const p = data.points, n = p.generation.length, G = Math.max(1, data.last_generation);
      const D = p.distance.map(num), E = p.efficiency.map(num), P = p.periodicity.map(num);
      const ref = data.reference;
      const refD = ref ? ref.distance.map(num) : [], refE = ref ? ref.efficiency.map(num) : [];
      const refP = ref ? ref.periodicity.map(num) : [];
      const fit = state.fitReference;
      const xr = range(fit ? D.concat(refD) : D);
      scatters = [["bl-de", E, refE, "efficiency η [m/J]"], ["bl-dp", P, refP, "periodicity P"]].map(([cls, Yv, refY, yl]) => {
        const pl = plot(views, cls, 470, 330, xr, range(fit ? Yv.concat(refY) : Yv), "distance D [m]", yl);
        const Yc = y => y === Infinity ? pl.top - 6 : pl.Y(y);
        if (ref) {
          const pts = refD.map((d, i) => [d, refY[i]]).filter(([d, y]) => Number.isFinite(d) && !Number.isNaN(y));
          el("svg:polyline", { class: "bl-ref", points: pts.map(([d, y]) => `${pl.X(d)},${Yc(y)}`).join(" ") }, pl.body);
          el("svg:text", { x: pl.w - 14, y: pl.top + 12, "text-anchor": "end", class: "bl-reflabel" }, pl.svg,
             `- - reference front ${ref.name}`);
        }
        const g = el("svg:g", { class: "bl-points" }, pl.body);
        const circles = new Array(n);
        const emb = i => !!(data.embedded && data.embedded[i]);
        const order = [...Array(n).keys()].filter(i => !emb(i)).concat([...Array(n).keys()].filter(emb));
        for (const i of order) {  // the embedded brachiators drawn last, on top: a click finds them
          if (!Number.isFinite(D[i]) || Number.isNaN(Yv[i])) continue;
          circles[i] = el("svg:circle", { cx: pl.X(D[i]).toFixed(1), cy: Yc(Yv[i]).toFixed(1), r: 3,
                                          fill: colour(p.generation[i] / G), "data-row": i,
                                          class: data.embedded && data.embedded[i] ? "pt pt-embedded" : "pt" }, g);
        }
        const ring = el("svg:circle", { class: "bl-ring", r: 7, cx: -99, cy: -99 }, pl.svg);
        const band = el("svg:rect", { class: "bl-brush", x: 0, y: 0, width: 0, height: 0, visibility: "hidden" }, pl.svg);
        let drag = null, dragged = false;
        const at = ev => {  // the event's point in the plot's own units (its viewBox), however the page scales it
          const b = pl.svg.getBoundingClientRect();
          return [(ev.clientX - b.left) * pl.w / b.width, (ev.clientY - b.top) * pl.h / b.height];
        };
        pl.svg.addEventListener("mousedown", ev => {
          if (ev.button !== 0) return;
          drag = at(ev); dragged = false;
          ev.preventDefault();
        });
        pl.svg.addEventListener("mousemove", ev => {
          if (!drag) return;
          const [x, y] = at(ev);
          if (Math.abs(x - drag[0]) + Math.abs(y - drag[1]) > 4) dragged = true;
          band.setAttribute("x", Math.min(x, drag[0])); band.setAttribute("y", Math.min(y, drag[1]));
          band.setAttribute("width", Math.abs(x - drag[0])); band.setAttribute("height", Math.abs(y - drag[1]));
          band.setAttribute("visibility", dragged ? "visible" : "hidden");
        });
        window.addEventListener("mouseup", ev => {
          if (!drag) return;
          const [x, y] = at(ev), start = drag;
          drag = null;
          if (!dragged) return;  // a click: the point under it is selected (below)
          const d = [pl.Xinv(Math.min(x, start[0])), pl.Xinv(Math.max(x, start[0]))];
          const v = [pl.Yinv(Math.max(y, start[1])), pl.Yinv(Math.min(y, start[1]))];
          const inf = Math.min(y, start[1]) <= pl.top - 6 && Math.max(y, start[1]) >= pl.top - 6;  // y = +inf's row
          brush(cls, d, v, inf, yl);
        });
        pl.svg.addEventListener("click", ev => {
          if (dragged) { dragged = false; return; }  // the end of a drag, not a click
          const row = ev.target.getAttribute && ev.target.getAttribute("data-row");
          if (row !== null && row !== undefined) select(Number(row));
        });
        pl.svg.addEventListener("mouseover", ev => {
          const row = ev.target.getAttribute && ev.target.getAttribute("data-row");
          if (row === null || row === undefined) return;
          const i = Number(row);
          hover.textContent = `generation ${p.generation[i]}, individual ${p.index[i]}: D ${fmt(D[i])} m, ` +
            `η ${fmt(E[i], 4)} m/J, P ${fmt(P[i])}, front ${p.rank[i]}`;
        });
        return { cls, circles, ring, band, X: pl.X, Y: Yc, Yv, svg: pl.svg };
      });
      fitLabel.style.display = data.reference ? "" : "none";
      legend.textContent = "";
      el("span", {}, legend, " colour: generation 0 ");
      el("span", { class: "bl-ramp", style: `background: linear-gradient(to right, ${VIRIDIS.map(c => `rgb(${c})`).join(", ")})` }, legend);
      el("span", {}, legend, ` ${data.last_generation}` + (data.embedded ? "; ringed: embedded, a click animates it" : ""));
      slider.max = String(data.last_generation);
      if (state.generation > data.last_generation || state.followLast) state.generation = data.last_generation;
      slider.value = String(state.generation);
      filter();
      if (state.selected !== null) ring(state.selected);
    }

    function filter() {
      const gens = data.points.generation, g = state.generation;
      genLabel.textContent = ` ${g} of ${data.last_generation} `;
      for (const s of scatters) {
        s.circles.forEach((c, i) => {
          if (!c) return;
          const gi = gens[i];
          const show = gi === g || (state.upTo && gi < g);
          c.style.display = show ? "" : "none";
          c.setAttribute("class", (gi === g ? "pt pt-now" : "pt") + (data.embedded && data.embedded[i] ? " pt-embedded" : ""));
        });
      }
    }
    // A region of one plot: the points shown (the generation slider's) whose D and y lie in it, listed; the list's
    // rows select (and play) their brachiator.
    const LISTED = 20;
    function brush(cls, d, v, inf, ylabel) {
      const p = data.points, D = p.distance.map(num);
      const Y = (cls === "bl-de" ? p.efficiency : p.periodicity).map(num);
      const plotted = scatters.find(s => s.cls === cls);
      picked = [];
      for (let i = 0; i < D.length; i++) {
        const c = plotted.circles[i];
        if (!c || c.style.display === "none") continue;
        const yIn = Y[i] === Infinity ? inf : (Y[i] >= v[0] && Y[i] <= v[1]);
        if (D[i] >= d[0] && D[i] <= d[1] && yIn) picked.push(i);
      }
      state.brush = { plot: cls, distance: d, y: v, rows: picked.slice() };
      for (const s of scatters) s.circles.forEach((c, i) => c && c.classList.remove("pt-picked"));
      for (const s of scatters) for (const i of picked) if (s.circles[i]) s.circles[i].classList.add("pt-picked");
      selection.textContent = "";
      const name = ylabel.split(" ")[0];
      el("p", { class: "bl-count" }, selection,
         `${picked.length} brachiator${picked.length === 1 ? "" : "s"} selected (distance ${fmt(d[0])} to ${fmt(d[1])} m, ` +
         `${name} ${fmt(v[0], 4)} to ${fmt(v[1], 4)}${inf ? " and +inf" : ""})` +
         (picked.length > LISTED ? `; the ${LISTED} longest listed` : "") + (picked.length ? "; click a row to see it" : ""));
      if (!picked.length) return;
      const order = picked.slice().sort((a, b) => (D[b] - D[a]) || (a - b)).slice(0, LISTED);
      const table = el("table", { class: "bl-picked" }, selection);
      const head = el("tr", {}, el("thead", {}, table));
      for (const c of ["row", "generation", "individual", "distance [m]", "efficiency [m/J]", "periodicity", "front"]) el("th", {}, head, c);
      const body = el("tbody", {}, table);
      for (const i of order) {
        const tr = el("tr", { "data-row": i }, body);
        for (const v of [i, p.generation[i], p.index[i], fmt(p.distance[i]), fmt(p.efficiency[i], 4), fmt(p.periodicity[i]), p.rank[i]]) {
          el("td", {}, tr, String(v));
        }
        tr.addEventListener("click", () => select(i));
      }
    }

    slider.addEventListener("input", () => {
      state.generation = Number(slider.value);
      state.followLast = state.generation === data.last_generation;
      filter();
    });
    upto.addEventListener("change", () => { state.upTo = upto.checked; filter(); });

    function ring(row) {
      const D = num(data.points.distance[row]);
      for (const s of scatters) {
        const y = num(s.Yv[row]);
        if (!Number.isFinite(D) || Number.isNaN(y)) { s.ring.setAttribute("cx", -99); continue; }
        s.ring.setAttribute("cx", s.X(D)); s.ring.setAttribute("cy", s.Y(y));
      }
    }

    async function select(row) {
      state.selected = row;
      ring(row);
      const p = data.points;
      let b = data.embedded ? data.embedded[row] : undefined;
      if (!b && api) {
        show(null, row, "simulating…");
        try {
          const r = await fetch(`${api}/individuals/${row}` + (state.version ? `?v=${state.version}` : ""));
          const doc = await r.json();
          if (!r.ok) { show(null, row, doc.error || `HTTP ${r.status}`); return; }
          b = doc;
        } catch (e) { show(null, row, `the explorer does not answer (${e})`); return; }
        if (state.selected !== row) return;
      }
      show(b || null, row, b ? "" : "Not embedded in this page (only each generation's front is): " +
           "`brachiate explore RUN_DIR` animates every brachiator.");
      void p;
    }

    // The detail of one brachiator: header, player, torques, grab states, fixed point, genome.
    function show(b, row, message) {
      const p = data.points;
      detail.textContent = "";
      state.shown = b; state.playing = false; state.frame = 0; state.time = 0;
      const head = el("div", { class: "bl-head" }, detail);
      const m = b ? b.measures : { distance: p.distance[row], efficiency: p.efficiency[row], periodicity: p.periodicity[row] };
      el("b", {}, head, `generation ${p.generation[row]}, individual ${p.index[row]} (row ${row}, front ${p.rank[row]}): `);
      head.appendChild(document.createTextNode("distance "));
      el("b", { class: "bl-distance", "data-value": String(m.distance) }, head, fmt(m.distance));
      head.appendChild(document.createTextNode(` m, efficiency ${fmt(m.efficiency, 4)} m/J, periodicity ${fmt(m.periodicity)}` +
        (b ? `, ${b.measures.swings} swings, stop: ${b.measures.stop_reason}, energy ${fmt(b.measures.energy)} J` : "")));
      if (message) el("p", { class: "bl-message" }, detail, message);
      if (!b) return;
      const tr = decode(b);
      state.trajectory = tr;
      const box = el("div", { class: "bl-player-box" }, detail);
      const canvas = el("canvas", { class: "bl-player", width: 640, height: 300 }, box);
      const bar = el("div", { class: "bl-bar" }, box);
      const play = el("button", { type: "button", class: "bl-play" }, bar, "play");
      const scrub = el("input", { type: "range", class: "bl-scrub", min: 0, max: tr.n - 1, value: 0, step: 1 }, bar);
      const speed = el("select", { class: "bl-speed" }, bar);
      for (const s of [0.25, 0.5, 1, 2, 4]) { const o = el("option", { value: s }, speed, `${s}×`); if (s === 1) o.selected = true; }
      state.speed = 1;
      function draw() {
        const i = state.frame, sw = tr.swing[i], h = b.handholds[sw];
        window.brachiateDraw(canvas, {
          arm_length: b.body.arm_length, torso_length: b.body.torso_length, hold: h, phi_s: tr.phi_s[i],
          theta: tr.theta[i], phi_f: tr.phi_f[i], handholds: b.handholds, follow: "hold",
          caption: `t = ${tr.t[i].toFixed(2)} s   swing ${sw + 1}   distance ${(h - b.handholds[0]).toFixed(2)} m`,
        });
        scrub.value = String(i);
        for (const c of cursors) c();
      }
      state.draw = draw;
      play.addEventListener("click", () => {
        state.playing = !state.playing; state.last = null; play.textContent = state.playing ? "pause" : "play";
      });
      scrub.addEventListener("input", () => { state.frame = Number(scrub.value); state.time = tr.t[state.frame]; draw(); });
      speed.addEventListener("change", () => { state.speed = Number(speed.value); });

      const cursors = [];
      const plots = el("div", { class: "bl-plots" }, detail);
      // torques: piecewise linear between the knots, zero after the last
      const tk = b.torques, K = tk.A.length, T = (K - 1) * b.knot_dt;
      const tq = plot(plots, "bl-torques", 360, 240, [0, T], range(tk.A.concat(tk.B, [0]), 0.08), "time in the swing [s]",
                      "torque [N m]");
      el("svg:line", { x1: tq.X(0), x2: tq.X(T), y1: tq.Y(0), y2: tq.Y(0), class: "bl-zero" }, tq.svg);
      for (const [k, c] of [["A", "#1f77b4"], ["B", "#ff7f0e"]]) {
        el("svg:polyline", { points: tk[k].map((v, i) => `${tq.X(i * b.knot_dt)},${tq.Y(v)}`).join(" "), stroke: c,
                             class: "bl-curve" }, tq.svg);
        el("svg:text", { x: tq.m.l + (k === "A" ? 4 : 64), y: 11, fill: c }, tq.svg, `motor ${k}`);
      }
      const tcur = el("svg:line", { class: "bl-cursor", y1: tq.top, y2: tq.h - tq.m.b }, tq.svg);
      cursors.push(() => {
        const i = state.frame, sw = tr.swing[i], t0 = sw === 0 ? 0 : b.grabs.t[sw - 1];
        const x = tq.X(Math.min(T, tr.t[i] - t0));
        tcur.setAttribute("x1", x); tcur.setAttribute("x2", x);
      });
      // grab states: alpha, theta, omega after each swing (the return map's sequence), and s* once known
      const gs = b.grabs, ns = gs.alpha.length;
      const gbox = el("div", { class: "bl-grabs" }, plots);
      const fpLines = {};
      if (ns === 0) el("p", {}, gbox, "No grab: the run stopped in its first swing.");
      for (const [k, label, c] of [["alpha", "α [rad]", "#2ca02c"], ["theta", "θ [rad]", "#d62728"], ["omega", "ω [rad/s]", "#9467bd"]]) {
        if (ns === 0) break;
        const vals = [b.start[{ alpha: 0, theta: 1, omega: 2 }[k]]].concat(gs[k]);
        const gp = plot(gbox, "bl-grab", 300, 110, [0, Math.max(1, ns)], range(vals, 0.1), k === "omega" ? "swing" : "", label, true);
        el("svg:polyline", { points: vals.map((v, i) => `${gp.X(i)},${gp.Y(v)}`).join(" "), stroke: c, class: "bl-curve" }, gp.svg);
        for (let i = 0; i < vals.length; i++) el("svg:circle", { cx: gp.X(i), cy: gp.Y(vals[i]), r: 2, fill: c }, gp.svg);
        fpLines[k] = gp;
        const gcur = el("svg:line", { class: "bl-cursor", y1: gp.top, y2: gp.h - gp.m.b }, gp.svg);
        cursors.push(() => { const x = gp.X(tr.swing[state.frame]); gcur.setAttribute("x1", x); gcur.setAttribute("x2", x); });
      }
      // the return map's nearest fixed point: asked of the explorer (about 0.2 s of Newton's method)
      const fpBox = el("div", { class: "bl-fp" }, detail);
      const fpButton = el("button", { type: "button", class: "bl-fp-button" }, fpBox, "nearest fixed point of the return map");
      const fpOut = el("span", { class: "bl-fp-out" }, fpBox, api ? "" : " (needs `brachiate explore`: Newton's method runs there)");
      if (!api) fpButton.disabled = true;
      fpButton.addEventListener("click", async () => {
        fpOut.textContent = " solving…";
        try {
          const r = await fetch(`${api}/individuals/${row}/fixed_point`);
          const f = await r.json();
          if (!r.ok) { fpOut.textContent = ` ${f.error || r.status}`; return; }
          const s = f.fixed_point.map(v => v.toFixed(4)).join(", ");
          fpOut.textContent = f.converged
            ? ` s* = (α, θ, ω) = (${s}), ${f.stable ? "stable" : "unstable"}, max |μ| = ${fmt(f.spectral_radius, 3)}, ` +
              `start → s* ${fmt(f.start_distance, 4)}, ${fmt(f.distance_per_swing, 3)} m a swing`
            : ` Newton's method did not converge (${f.status}; residual ${fmt(f.residual, 6)})`;
          if (f.converged) {
            ["alpha", "theta", "omega"].forEach((k, j) => {
              const gp = fpLines[k];
              if (!gp) return;
              el("svg:line", { x1: gp.X(0), x2: gp.X(Math.max(1, ns)), y1: gp.Y(f.fixed_point[j]), y2: gp.Y(f.fixed_point[j]),
                               class: "bl-fpline" }, gp.svg);
            });
          }
        } catch (e) { fpOut.textContent = ` the explorer does not answer (${e})`; }
      });
      // the genome, and GENOME.json
      const gen = el("details", { class: "bl-genome" }, detail);
      el("summary", {}, gen, "genome (25 genes)");
      const table = el("table", {}, gen);
      const r1 = el("tr", {}, table), r2 = el("tr", {}, table);
      b.genes.forEach((name, i) => { el("th", {}, r1, name); el("td", {}, r2, b.genome[i].toPrecision(6)); });
      const doc = { genome: b.genome, body: b.body, simulation: b.simulation, run: data.name,
                    generation: b.generation, index: b.index, measures: b.measures };
      const save = el("a", { class: "bl-save", download: "GENOME.json",
                             href: "data:application/json;charset=utf-8," + encodeURIComponent(JSON.stringify(doc, null, 1) + "\n") },
                      detail, "save GENOME.json");
      save.setAttribute("role", "button");
      draw();
    }

    function tick(now) {
      const tr = state.trajectory;
      if (state.playing && tr && state.draw) {
        if (state.last !== null) state.time += (now - state.last) / 1000 * state.speed;
        state.last = now;
        if (state.time > tr.t[tr.n - 1]) state.time = 0;
        let lo = 0, hi = tr.n - 1;
        while (lo < hi) { const mid = (lo + hi) >> 1; if (tr.t[mid] < state.time) lo = mid + 1; else hi = mid; }
        state.frame = lo;
        state.draw();
      }
      requestAnimationFrame(tick);
    }

    // live: the explorer says when the run commits a generation, changes or goes away
    async function poll() {
      try {
        const r = await fetch(`${api}/status`);
        const s = await r.json();
        state.status = s.state;
        status.textContent = s.message || "";
        status.className = "bl-status bl-" + s.state;
        if (s.version && s.version !== state.version && s.state !== "deleted" && s.state !== "damaged") {
          const pr = await fetch(`${api}/points`);
          if (pr.ok) {
            const doc = await pr.json();
            data = Object.assign({}, data, doc);
            state.version = doc.version;
            drawScatters();
          }
        }
      } catch (e) {
        status.textContent = `the explorer does not answer (${e}); the page shows what it read before`;
        status.className = "bl-status bl-gone";
      }
      setTimeout(poll, data.poll_ms || 2000);
    }

    state.followLast = true;
    drawScatters();
    if (data.status) status.textContent = data.status;
    requestAnimationFrame(tick);
    if (api) setTimeout(poll, data.poll_ms || 2000);
  }

  window.brachiateLinked = { mount, views: {} };
})();

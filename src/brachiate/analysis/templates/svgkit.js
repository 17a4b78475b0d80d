"use strict";
// What the report's charts (charts.js) and the linked scatter (linked.js) both draw with: SVG's namespace, as
// the HTML parser gives it (the page names no URL), and the viridis colour ramp (five of matplotlib's stops,
// interpolated). Inlined before each of them; defined once on the page.
(function () {
  if (window.brachiateSvg) return;
  const probe = document.createElement("div");
  probe.innerHTML = "<svg></svg>";
  const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  function viridis(f) {  // f in [0, 1] (clipped) to an rgb() colour
    const x = Math.min(1, Math.max(0, f)) * (VIRIDIS.length - 1), i = Math.min(VIRIDIS.length - 2, Math.floor(x));
    const a = VIRIDIS[i], b = VIRIDIS[i + 1], u = x - i;
    return `rgb(${a.map((c, k) => Math.round(c + u * (b[k] - c))).join(",")})`;
  }
  window.brachiateSvg = { SVG: probe.firstChild.namespaceURI, VIRIDIS, viridis };
})();

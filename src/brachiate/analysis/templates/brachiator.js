/* The brachiator at one instant on a canvas, drawn the same way by the report's player (run.html, where
   this file is included by Jinja2) and by the linked view's (linked.js, whose fragment inlines it): the bar
   and its handholds, the swing arm from the hold to the shoulder, the free arm, the torso, and a caption.
   `pose`: arm_length L and torso_length l [m], hold (the swing arm's handhold, x [m]), the angles phi_s,
   theta and phi_f [rad] (docs/model.md), handholds (x of each [m]), follow ("shoulder": the view keeps the
   shoulder in the middle; otherwise the hold), caption (a line of text). */
(function () {
  "use strict";
  function drawBrachiator(canvas, pose) {
    const ctx = canvas.getContext("2d");
    const L = pose.arm_length, l = pose.torso_length, h = pose.hold;
    const ps = pose.phi_s, th = pose.theta, pf = pose.phi_f;
    const sx = h + L * Math.sin(ps), sy = -L * Math.cos(ps);
    const fx = sx - L * Math.sin(pf), fy = sy + L * Math.cos(pf);
    const px = sx + l * Math.sin(th), py = sy - l * Math.cos(th);
    const scale = canvas.height / (2 * L + 0.6), cx = canvas.width / 2, top = 0.3 * scale;
    const centre = pose.follow === "shoulder" ? sx : h;
    const X = x => cx + (x - centre) * scale, Y = y => top - y * scale;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.strokeStyle = "#555"; ctx.lineWidth = 4;
    ctx.beginPath(); ctx.moveTo(0, Y(0)); ctx.lineTo(canvas.width, Y(0)); ctx.stroke();
    ctx.fillStyle = "#000";
    for (const x of pose.handholds) {
      const u = X(x);
      if (u < -10 || u > canvas.width + 10) continue;
      ctx.beginPath(); ctx.moveTo(u - 6, Y(0) + 2); ctx.lineTo(u + 6, Y(0) + 2); ctx.lineTo(u, Y(0) + 12); ctx.fill();
    }
    function seg(ax, ay, bx, by, color, width) {
      ctx.strokeStyle = color; ctx.lineWidth = width; ctx.lineCap = "round";
      ctx.beginPath(); ctx.moveTo(X(ax), Y(ay)); ctx.lineTo(X(bx), Y(by)); ctx.stroke();
    }
    seg(h, 0, sx, sy, "#1f77b4", 5);
    seg(sx, sy, fx, fy, "#17becf", 5);
    seg(sx, sy, px, py, "#ff7f0e", 10);
    ctx.fillStyle = "#000"; ctx.beginPath(); ctx.arc(X(sx), Y(sy), 4, 0, 2 * Math.PI); ctx.fill();
    ctx.font = "14px monospace";
    ctx.fillText(pose.caption, 10, canvas.height - 12);
  }
  window.brachiateDraw = drawBrachiator;
})();

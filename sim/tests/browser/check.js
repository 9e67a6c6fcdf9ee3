// Run by headless Chromium on a copy of report.html (sim/tests/report_browser.rs):
// for every figure, the SVG text that leaves the drawing (clipped),
// pairs of labels that overlap, and how many data marks it draws.
// The result goes into <pre id="tvapf-check"> as URI-encoded JSON.
(function () {
  const out = { figures: [] };
  for (const fig of document.querySelectorAll("figure")) {
    const r = { id: fig.id, texts: 0, clipped: [], overlaps: [], marks: 0 };
    const svg = fig.querySelector("svg");
    if (!svg) {
      r.clipped.push("no svg");
      out.figures.push(r);
      continue;
    }
    const sr = svg.getBoundingClientRect();
    const boxes = [];
    for (const t of svg.querySelectorAll("text")) {
      const text = t.textContent.trim();
      if (!text) continue;
      r.texts++;
      const b = t.getBoundingClientRect();
      const box = [b.left - sr.left, b.top - sr.top, b.right - sr.left, b.bottom - sr.top];
      if (box[0] < -0.5 || box[1] < -0.5 || box[2] > sr.width + 0.5 || box[3] > sr.height + 0.5) {
        r.clipped.push(text + " at " + box.map(Math.round).join(","));
      }
      boxes.push([box, text]);
    }
    for (let i = 0; i < boxes.length; i++) {
      for (let j = i + 1; j < boxes.length; j++) {
        const [a, ta] = boxes[i];
        const [b, tb] = boxes[j];
        const w = Math.min(a[2], b[2]) - Math.max(a[0], b[0]);
        const h = Math.min(a[3], b[3]) - Math.max(a[1], b[1]);
        if (w > 2 && h > 2) r.overlaps.push(ta + " / " + tb);
      }
    }
    for (const p of svg.querySelectorAll("polyline, polygon, path")) {
      const n = (p.getAttribute("points") || p.getAttribute("d") || "").trim().split(/\s+/).length;
      if (n >= 5) r.marks += n;
    }
    r.marks += svg.querySelectorAll("circle").length;
    const rects = svg.querySelectorAll("rect").length;
    if (rects > 40) r.marks += rects;
    out.figures.push(r);
  }
  const pre = document.createElement("pre");
  pre.id = "tvapf-check";
  pre.textContent = encodeURIComponent(JSON.stringify(out));
  document.body.appendChild(pre);
})();

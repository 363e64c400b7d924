// guardian studio: SVG pictures drawn by the page itself (no library): the Pareto scatter of
// a front and the grid scene a registered view returns (engine/studio/views.py).
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";

function svgNode(tag, attributes, text) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [name, value] of Object.entries(attributes || {})) node.setAttribute(name, String(value));
  if (text !== undefined) node.textContent = text;
  return node;
}

// ------------------------------------------------------------------ Pareto scatter
// points: [{objectives: {name: value}}]; poss: the chosen point's {objectives} or null.
function samePoint(a, b, names) { return names.every((n) => a[n] === b[n]); }

function paretoScatter(points, poss, xName, yName) {
  const width = 320, height = 240, margin = 40;
  const svg = svgNode("svg", { width, height, viewBox: `0 0 ${width} ${height}`, class: "scatter",
                               role: "img", "aria-label": `Pareto front: ${xName} against ${yName}` });
  const all = points.map((p) => p.objectives).concat(poss ? [poss.objectives] : []);
  const range = (name) => {
    const values = all.map((o) => Number(o[name] ?? 0));
    const low = Math.min(...values), high = Math.max(...values);
    return low === high ? [low - 1, high + 1] : [low, high];
  };
  const [x0, x1] = range(xName), [y0, y1] = yName ? range(yName) : [-1, 1];
  const sx = (v) => margin + (Number(v) - x0) / (x1 - x0) * (width - 2 * margin);
  const sy = (v) => height - margin - (Number(v ?? 0) - y0) / (y1 - y0) * (height - 2 * margin);
  svg.appendChild(svgNode("line", { x1: margin, y1: height - margin, x2: width - margin, y2: height - margin, class: "axis" }));
  svg.appendChild(svgNode("line", { x1: margin, y1: margin, x2: margin, y2: height - margin, class: "axis" }));
  svg.appendChild(svgNode("text", { x: width / 2, y: height - 8, "text-anchor": "middle" }, `${xName} (${x0}..${x1})`));
  if (yName) svg.appendChild(svgNode("text", { x: 12, y: height / 2, transform: `rotate(-90 12 ${height / 2})`, "text-anchor": "middle" },
                                     `${yName} (${y0}..${y1})`));
  const names = Object.keys(all[0] || {});
  for (const point of points) {
    const chosen = poss && samePoint(point.objectives, poss.objectives, names);
    const dot = svgNode("circle", { cx: sx(point.objectives[xName]), cy: sy(yName ? point.objectives[yName] : 0),
                                    r: chosen ? 8 : 5, class: chosen ? "front-point poss" : "front-point" });
    dot.dataset.objectives = JSON.stringify(point.objectives);
    dot.appendChild(svgNode("title", {}, (chosen ? "chosen POSS: " : "") + JSON.stringify(point.objectives)));
    svg.appendChild(dot);
  }
  if (poss && !points.some((p) => samePoint(p.objectives, poss.objectives, names))) {
    const dot = svgNode("circle", { cx: sx(poss.objectives[xName]), cy: sy(yName ? poss.objectives[yName] : 0), r: 8,
                                    class: "front-point poss" });
    dot.dataset.objectives = JSON.stringify(poss.objectives);
    dot.appendChild(svgNode("title", {}, "chosen POSS: " + JSON.stringify(poss.objectives)));
    svg.appendChild(dot);
  }
  return svg;
}

// ------------------------------------------------------------------ grid scene of a view
function heatColour(value, low, high) {
  if (value === null || value === undefined) return "#f4f4f4";
  const t = high > low ? (value - low) / (high - low) : 0.5;  // pale yellow (low) to deep orange (high)
  const hue = 55 - 40 * t, light = 92 - 42 * t;
  return `hsl(${hue}, 90%, ${light}%)`;
}

function markerShape(kind, x, y, size) {
  const colour = kind.color || "#555";
  if (kind.shape === "square") return svgNode("rect", { x: x - size, y: y - size, width: 2 * size, height: 2 * size, fill: colour });
  if (kind.shape === "triangle") return svgNode("polygon", { points: `${x},${y - size} ${x - size},${y + size} ${x + size},${y + size}`, fill: colour });
  return svgNode("circle", { cx: x, cy: y, r: size, fill: colour });
}

function gridScene(scene, onMarker) {
  const cell = Math.max(6, Math.min(72, Math.floor(480 / Math.max(scene.rows, scene.cols))));
  const width = scene.cols * cell, height = scene.rows * cell;
  const svg = svgNode("svg", { width, height, viewBox: `0 0 ${width} ${height}`, class: "scene", role: "img",
                               "aria-label": scene.caption || "view" });
  const values = scene.cells.map((c) => c.value).filter((v) => v !== null && v !== undefined);
  const low = Math.min(...values), high = Math.max(...values);
  for (const c of scene.cells) {
    const rect = svgNode("rect", { x: (c.col - 1) * cell, y: (c.row - 1) * cell, width: cell, height: cell,
                                   fill: heatColour(c.value, low, high), class: "cell" });
    rect.dataset.row = c.row; rect.dataset.col = c.col;
    rect.appendChild(svgNode("title", {}, `(${c.row},${c.col}) value ${c.value ?? "?"}` +
                                         (c.marks.length ? ` · ${c.marks.join(", ")}` : "")));
    svg.appendChild(rect);
    for (const mark of c.marks) {
      const style = (scene.marks || {})[mark] || {};
      svg.appendChild(svgNode("rect", { x: (c.col - 1) * cell + 2, y: (c.row - 1) * cell + 2, width: cell - 4, height: cell - 4,
                                        fill: "none", stroke: style.color || "#000", "stroke-width": 3, class: `mark ${mark}` }));
    }
  }
  const sharing = {};  // markers on one cell are drawn side by side
  for (const m of scene.markers) (sharing[`${m.row},${m.col}`] ||= []).push(m);
  for (const group of Object.values(sharing)) {
    group.forEach((m, index) => {
      const slot = cell / group.length;
      const x = (m.col - 1) * cell + slot * (index + 0.5), y = (m.row - 0.5) * cell;
      const size = Math.max(3, Math.min(slot, cell) * 0.3);
      const node = svgNode("g", { class: `marker ${m.kind}` + (m.clickable ? " clickable" : "") });
      node.dataset.id = m.id;
      node.appendChild(markerShape((scene.kinds || {})[m.kind] || {}, x, y, size));
      if (cell >= 24) node.appendChild(svgNode("text", { x, y: y + size + 11, "text-anchor": "middle", class: "marker-label" }, m.label));
      node.appendChild(svgNode("title", {}, `${m.label} (${((scene.kinds || {})[m.kind] || {}).label || m.kind}) at (${m.row},${m.col})`));
      if (m.clickable) node.addEventListener("click", () => onMarker(m.id));
      svg.appendChild(node);
    });
  }
  return svg;
}

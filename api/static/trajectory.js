// The champion's top view (thesis Fig. 7.7): the x/y path of the centre block, to scale.

import { h, svg } from "./dom.js";
import { number } from "./format.js";

function ticks(low, high, count = 5) {
  const span = high - low;
  const raw = span / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * power).find((s) => span / s <= count) || power * 10;
  const out = [];
  for (let t = Math.ceil(low / step) * step; t <= high + 1e-9; t += step) out.push(Number(t.toFixed(6)));
  return out;
}

/** An SVG of `points` ([t, x, y, z] rows) with the start and the end marked; equal axes. */
export function topView(points) {
  const xs = points.map((p) => p[1]);
  const ys = points.map((p) => p[2]);
  let [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  // At least 0.5 m on each side, so a robot that barely moved is not blown up to full size.
  const span = Math.max(x1 - x0, y1 - y0, 0.5) * 1.15;
  const [cx, cy] = [(x0 + x1) / 2, (y0 + y1) / 2];
  [x0, x1, y0, y1] = [cx - span / 2, cx + span / 2, cy - span / 2, cy + span / 2];
  const size = 320;
  const margin = { left: 48, bottom: 36, top: 12, right: 12 };
  const sx = (x) => margin.left + ((x - x0) / span) * size;
  const sy = (y) => margin.top + (1 - (y - y0) / span) * size;  // y up, as seen from above
  const width = margin.left + size + margin.right;
  const height = margin.top + size + margin.bottom;
  const grid = [];
  for (const t of ticks(x0, x1)) {
    grid.push(svg("line", { x1: sx(t), x2: sx(t), y1: margin.top, y2: margin.top + size, class: "grid" }));
    grid.push(svg("text", { x: sx(t), y: margin.top + size + 16, class: "tick", "text-anchor": "middle" }, number(t, 3)));
  }
  for (const t of ticks(y0, y1)) {
    grid.push(svg("line", { x1: margin.left, x2: margin.left + size, y1: sy(t), y2: sy(t), class: "grid" }));
    grid.push(svg("text", { x: margin.left - 6, y: sy(t) + 4, class: "tick", "text-anchor": "end" }, number(t, 3)));
  }
  const path = points.map((p) => `${sx(p[1]).toFixed(1)},${sy(p[2]).toFixed(1)}`).join(" ");
  const first = points[0];
  const last = points[points.length - 1];
  const moved = Math.hypot(last[1] - first[1], last[2] - first[2]);
  const label = `Top view of the centre block: from (${number(first[1])} m, ${number(first[2])} m) `
    + `to (${number(last[1])} m, ${number(last[2])} m), ${number(moved)} m apart`;
  const figure = svg("svg", {
    viewBox: `0 0 ${width} ${height}`, class: "topview", role: "img", "aria-label": label,
  },
  svg("rect", { x: margin.left, y: margin.top, width: size, height: size, class: "frame" }),
  grid,
  svg("text", { x: margin.left + size / 2, y: height - 4, class: "axis", "text-anchor": "middle" }, "x (m)"),
  svg("text", {
    x: 12, y: margin.top + size / 2, class: "axis", "text-anchor": "middle",
    transform: `rotate(-90 12 ${margin.top + size / 2})`,
  }, "y (m)"),
  svg("polyline", { points: path, class: "path" }),
  svg("circle", { cx: sx(first[1]), cy: sy(first[2]), r: 6, class: "start" }, svg("title", {}, "start")),
  svg("rect", { x: sx(last[1]) - 5, y: sy(last[2]) - 5, width: 10, height: 10, class: "end" }, svg("title", {}, "end")));
  const legend = h("p", { class: "legend" },
    h("span", { class: "key start" }, "start"), h("span", { class: "key end" }, "end"),
    h("span", { class: "key path" }, `path, ${number(last[0], 3)} s`));
  return h("div", { class: "topview-wrap" }, figure, legend);
}

// The champion's top view (thesis Fig. 7.7): the x/y path of the centre block, to scale,
// inside the arena's walls and with the walk target, as `gaitlab eval --plot` draws them.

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

/** A five-pointed star of outer radius `r` at (cx, cy): the target, as in the CLI's figure. */
function star(cx, cy, r) {
  const corners = [];
  for (let k = 0; k < 10; k += 1) {
    const angle = -Math.PI / 2 + (k * Math.PI) / 5;
    const radius = k % 2 ? r * 0.45 : r;
    corners.push(`${(cx + radius * Math.cos(angle)).toFixed(1)},${(cy + radius * Math.sin(angle)).toFixed(1)}`);
  }
  return `M${corners.join(" L")} Z`;
}

/** The walls' outline as one even-odd path: outer square, then the inner faces at ±s. */
function wallsPath(s, thickness, sx, sy) {
  const square = (r) => `M${sx(-r)},${sy(-r)} L${sx(r)},${sy(-r)} L${sx(r)},${sy(r)} L${sx(-r)},${sy(r)} Z`;
  return `${square(s + thickness)} ${square(s)}`;
}

/**
 * An SVG of `points` ([t, x, y, z] rows) with the start and the end marked; equal axes.
 * `arena` ({half_size, wall_height, wall_thickness}) and `target` ([x, y]) come from the
 * run's config through the API, as `gaitlab eval --plot` draws them.
 */
export function topView(points, { arena = null, target = null } = {}) {
  const walls = arena && arena.wall_height > 0 ? arena : null;
  const xs = points.map((p) => p[1]);
  const ys = points.map((p) => p[2]);
  if (walls) {
    const r = walls.half_size + walls.wall_thickness;
    xs.push(-r, r);
    ys.push(-r, r);
  }
  if (target) {
    xs.push(target[0]);
    ys.push(target[1]);
  }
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
  walls ? svg("path", {
    d: wallsPath(walls.half_size, walls.wall_thickness, sx, sy), class: "walls", "fill-rule": "evenodd",
    "data-half-size": walls.half_size,
  }, svg("title", {}, `walls: inner faces at ±${number(walls.half_size)} m`)) : null,
  svg("polyline", { points: path, class: "path" }),
  target ? svg("path", {
    d: star(sx(target[0]), sy(target[1]), 9), class: "target", "data-x": target[0], "data-y": target[1],
  }, svg("title", {}, `target (${number(target[0])} m, ${number(target[1])} m)`)) : null,
  svg("circle", { cx: sx(first[1]), cy: sy(first[2]), r: 6, class: "start" }, svg("title", {}, "start")),
  svg("rect", { x: sx(last[1]) - 5, y: sy(last[2]) - 5, width: 10, height: 10, class: "end" }, svg("title", {}, "end")));
  const legend = h("p", { class: "legend" },
    h("span", { class: "key start" }, "start"), h("span", { class: "key end" }, "end"),
    h("span", { class: "key path" }, `path, ${number(last[0], 3)} s`),
    walls ? h("span", { class: "key walls" }, "walls") : null,
    target ? h("span", { class: "key target" }, "target") : null);
  return h("div", { class: "topview-wrap" }, figure, legend);
}

// Line and bar charts over generations with uPlot (from npm, served under /vendor/uplot/).
// Without the library the page still works: each chart says so and shows its last values.

import { h, fill } from "./dom.js";
import { number } from "./format.js";

let library = null;

/** uPlot, loaded once; resolves with null when it is not installed. */
export function loadChartLibrary() {
  if (!library) {
    library = import("/vendor/uplot/uPlot.esm.js")
      .then((module) => {
        document.head.append(h("link", { rel: "stylesheet", href: "/vendor/uplot/uPlot.min.css" }));
        return module.default;
      })
      .catch(() => null);
  }
  return library;
}

/** The newest draw of each chart: its id, how many points it drew, and when (ms). */
export const renderLog = [];

const HEIGHT = 220;
const INTEGER_STEPS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000, 10000];

/**
 * The points of series `si` with no neighbour to draw a line to: a series of one point, or
 * a value between gaps, is otherwise invisible (a line needs two points). null: none.
 */
function isolated(u, si) {
  const ys = u.data[si];
  const out = [];
  for (let i = 0; i < ys.length; i += 1) {
    if (ys[i] === null || ys[i] === undefined) continue;
    const before = i > 0 && ys[i - 1] !== null && ys[i - 1] !== undefined;
    const after = i < ys.length - 1 && ys[i + 1] !== null && ys[i + 1] !== undefined;
    if (!before && !after) out.push(i);
  }
  return out.length ? out : null;
}

function formatter(unit) {
  return (_u, value) => (value === null || value === undefined ? "–" : `${number(value, 4)}${unit ? ` ${unit}` : ""}`);
}

/**
 * A chart of several series over the generations: `series` are {label, color, dash?,
 * bars?, stepped?}; `log` draws the y axis logarithmically (fitness spans 1000x when an
 * unstable episode is in the population). `note(index)` is a line under the chart about
 * the point the cursor is on (the newest one when it is off the chart).
 */
export class SeriesChart {
  constructor(parent, { id, title, unit = "", yLabel = "", series, log = false, xLabel = "generation", note = null }) {
    this.options = { id, title, unit, yLabel, series, log, xLabel, note };
    this.plot = h("div", { class: "plot" });
    this.fallback = h("p", { class: "muted chart-fallback", hidden: true });
    this.noteLine = h("p", { class: "muted small chart-note", id: `${id}-note`, hidden: !note });
    this.element = h("figure", { class: "chart card", id, dataset: { points: "0" } },
      h("figcaption", {}, title), this.plot, this.fallback, this.noteLine);
    parent.append(this.element);
    this.data = null;
    this.chart = null;
    this.ready = loadChartLibrary().then((uPlot) => {
      this.uPlot = uPlot;
      if (!uPlot) {
        this.fallback.hidden = false;
        this.fallback.textContent = "Chart unavailable (the chart library is not installed).";
        this.element.classList.add("unavailable");
      }
      if (this.data) this.setData(this.data);
    });
  }

  _make(uPlot) {
    const { unit, yLabel, series, log, xLabel } = this.options;
    const width = Math.max(this.plot.clientWidth, 260);
    const bars = uPlot.paths.bars ? uPlot.paths.bars({ size: [0.8, 12] }) : null;
    const stepped = uPlot.paths.stepped ? uPlot.paths.stepped({ align: 1 }) : null;
    const opts = {
      width,
      height: HEIGHT,
      scales: {
        // One generation: half a step each side puts its point mid-chart, not on the edge.
        x: { time: false, range: (_u, min, max) => (min === max ? [min - 0.5, max + 0.5] : [min, max]) },
        y: log ? { distr: 3 } : { auto: true },
      },
      axes: [
        {
          label: xLabel, labelSize: 20, size: 36,
          // Generations are whole numbers: no tick at 0.5 of one.
          incrs: xLabel === "generation" ? INTEGER_STEPS : undefined,
          values: (_u, ticks) => ticks.map((t) => (t === null ? "" : number(t, 4))),
        },
        {
          label: yLabel, labelSize: 20, size: 56,
          // A log axis leaves some ticks unlabelled (null); they stay blank.
          values: (_u, ticks) => ticks.map((t) => (t === null ? "" : number(t, 3))),
        },
      ],
      legend: { live: true },
      cursor: { drag: { x: true, y: false } },
      series: [
        { label: xLabel, value: (_u, v) => (v === null ? "–" : String(v)) },
        ...series.map((s) => ({
          label: s.label,
          stroke: s.color,
          width: s.bars ? 0 : 2,
          fill: s.bars ? `${s.color}cc` : undefined,
          dash: s.dash,
          paths: s.bars ? bars : s.stepped ? stepped : undefined,
          // No dots on a line of many points; a lone point (a run's first generation) gets one.
          points: s.bars ? { show: false } : { show: false, filter: isolated, size: 8, fill: s.color, stroke: s.color },
          value: formatter(unit),
        })),
      ],
      hooks: {
        // Off the chart, the legend shows the newest generation's values instead of dashes.
        setCursor: [(u) => {
          const idx = u.cursor.idx;
          if (idx === null || idx === undefined) this._legendLast(u);
          else this._note(idx);
        }],
        draw: [
          (u) => {
            const entry = { id: this.options.id, points: u.data[0].length, at: performance.now() };
            const at = renderLog.findIndex((e) => e.id === entry.id);
            if (at >= 0) renderLog[at] = entry; else renderLog.push(entry);
            if (u.cursor.idx === null || u.cursor.idx === undefined) this._legendLast(u);
          },
        ],
      },
    };
    this.chart = new uPlot(opts, this._clean(this.data), this.plot);
    this.resizer = new ResizeObserver(() => {
      const w = Math.max(this.plot.clientWidth, 260);
      if (this.chart && Math.abs(w - this.chart.width) > 2) this.chart.setSize({ width: w, height: HEIGHT });
    });
    this.resizer.observe(this.plot);
  }

  _legendLast(u) {
    const n = u.data[0].length;
    if (n) u.setLegend({ idx: n - 1 }, false);
    this._note(n - 1);
  }

  _note(idx) {
    if (!this.options.note || idx < 0) return;
    this.noteLine.textContent = this.options.note(idx) || "";
  }

  _clean(data) {
    // A log axis cannot show 0 or less: those points become gaps.
    if (!this.options.log) return data;
    return [data[0], ...data.slice(1).map((ys) => ys.map((v) => (v !== null && v > 0 ? v : null)))];
  }

  /** Columns [xs, ys1, ys2, ...]: the whole series so far (uPlot redraws 1000s of points fast). */
  setData(data) {
    this.data = data;
    this.element.dataset.points = String(data[0].length);
    if (this.uPlot === undefined) return;  // the library is still loading: drawn once it is
    if (this.uPlot === null) {
      this._describe(data);
      this._note(data[0].length - 1);
      return;
    }
    if (!this.chart) this._make(this.uPlot);
    else this.chart.setData(this._clean(data));
  }

  _describe(data) {
    const n = data[0].length;
    if (!n) return;
    const last = this.options.series.map((s, i) => `${s.label} ${formatter(this.options.unit)(null, data[i + 1][n - 1])}`);
    const x = data[0][n - 1];
    const at = this.options.xLabel === "generation" ? `Generation ${x}` : `At ${this.options.xLabel} ${number(x, 4)}`;
    fill(this.fallback, "Chart unavailable (the chart library is not installed). ", `${at}: ${last.join(", ")}.`);
  }

  dispose() {
    this.resizer?.disconnect();
    this.chart?.destroy();
    this.chart = null;
  }
}

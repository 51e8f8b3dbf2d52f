// The compare page (#/compare?runs=1,2,3 or ?experiment=7): the runs' curves overlaid with
// their mean and min-max band, on generations or on evaluations, the configs key by key
// (what differs highlighted) and the champions side by side, a replay each if rendered.

import { api } from "./api.js";
import { loadChartLibrary, renderLog } from "./charts.js";
import { h, fill } from "./dom.js";
import { metres, number } from "./format.js";

const COLORS = ["#2563eb", "#d97706", "#16a34a", "#dc2626", "#7c3aed", "#0891b2", "#db2777", "#65a30d"];
const METRICS = [
  ["best_f", "Best fitness (m, lower is better)"],
  ["mean_f", "Mean EA-f fitness (m)"],
  ["tree_size_mean", "Mean tree size (nodes)"],
  ["evaluations", "Evaluations per generation"],
];

/** The largest vertical extent (CSS px) between the band's two series, as drawn. */
function bandHeight(u, [upper, lower]) {
  let tallest = 0;
  u.data[0].forEach((_x, i) => {
    const [high, low] = [u.data[upper][i], u.data[lower][i]];
    if (high === null || low === null || high === undefined || low === undefined) return;
    tallest = Math.max(tallest, Math.abs(u.valToPos(low, "y") - u.valToPos(high, "y")));
  });
  return Math.round(tallest * 10) / 10;
}

/** One overlay chart: a line per run, the mean (black) and the min-max band (grey). */
function overlay(parent, uPlot, id, title, comparison, metric, axis) {
  const figure = h("figure", { class: "chart card", id }, h("figcaption", {}, title));
  const plot = h("div", { class: "plot" });
  figure.append(plot);
  parent.append(figure);
  const spread = axis === "generation" ? comparison.by_generation : comparison.by_evaluations;
  const xs = spread.x;
  const runs = comparison.series.map((s) => {
    const own = axis === "generation" ? s.generation : s.evaluations_cumulative;
    const at = new Map(own.map((x, i) => [x, s[metric][i]]));
    return xs.map((x) => (at.has(x) ? at.get(x) : null));
  });
  const several = comparison.runs.length > 1;
  const data = [xs, ...runs];
  const series = [{ label: axis === "generation" ? "generation" : "evaluations" },
    ...comparison.runs.map((r, i) => ({
      label: `#${r.id} seed ${r.seed}`, stroke: COLORS[i % COLORS.length], width: 1.5,
      points: { show: xs.length <= 2, size: 6 }, spanGaps: true,
    }))];
  const bands = [];
  if (several) {
    const base = data.length;
    data.push(spread.mean[metric], spread.max[metric], spread.min[metric]);
    series.push({ label: "mean", stroke: "#111827", width: 2.5, points: { show: xs.length <= 2, size: 7 } },
      { label: "max", stroke: "#9ca3af", width: 0.5 }, { label: "min", stroke: "#9ca3af", width: 0.5 });
    bands.push({ series: [base + 1, base + 2], fill: "rgba(107,114,128,0.2)" });
  }
  figure.dataset.points = String(xs.length);
  figure.dataset.runs = String(comparison.runs.length);
  figure.dataset.band = String(bands.length > 0);
  if (!uPlot) {
    figure.append(h("p", { class: "muted chart-fallback" }, "Chart unavailable (the chart library is not installed)."));
    return null;
  }
  const chart = new uPlot({
    width: Math.max(plot.clientWidth, 300), height: 240,
    scales: { x: { time: false } },
    axes: [{ label: axis === "generation" ? "generation" : "evaluations so far" }, { size: 56 }],
    series, bands,
    hooks: {
      draw: [(u) => {
        renderLog.push({ id, points: u.data[0].length });
        // How tall the drawn band is at its widest, in CSS px: seeds whose curves
        // coincide draw a band of height 0, which looks like no spread at all.
        if (bands.length) figure.dataset.bandPx = String(bandHeight(u, bands[0].series));
      }],
    },
  }, data, plot);
  return chart;
}

function configTable(comparison, showAll) {
  const rows = comparison.config.filter((row) => showAll || row.differs);
  return h("div", { class: "table-wrap" }, h("table", { class: "config-table", id: "compare-config", "aria-label": "Configs" },
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "key"), comparison.runs.map((r) => h("th", { scope: "col" }, `#${r.id}`)))),
    h("tbody", {}, rows.length ? rows.map((row) => h("tr", { class: row.differs ? "differs" : null, dataset: { key: row.key } },
      h("th", { scope: "row" }, h("code", {}, row.key)),
      row.values.map((v) => h("td", {}, v === undefined || v === null ? "–" : JSON.stringify(v)))))
      : h("tr", {}, h("td", { colspan: comparison.runs.length + 1, class: "empty" }, "The configs are the same.")))));
}

function championsTable(comparison) {
  const terms = [...new Set(comparison.champions.flatMap((c) => (c ? Object.keys(c.terms) : [])))];
  const cell = (c, read) => h("td", { class: "num" }, c ? read(c) : "–");
  return h("div", { class: "table-wrap" }, h("table", { class: "champions-table", id: "compare-champions", "aria-label": "Champions" },
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, ""), comparison.runs.map((r) => h("th", { scope: "col" },
      h("a", { href: `#/runs/${r.id}` }, `#${r.id}`), ` seed ${r.seed}`)))),
    h("tbody", {},
      h("tr", {}, h("th", { scope: "row" }, "fitness"), comparison.champions.map((c) => cell(c, (x) => metres(x.fitness, 4)))),
      h("tr", {}, h("th", { scope: "row" }, "distance"), comparison.champions.map((c) => cell(c, (x) => metres(x.distance)))),
      h("tr", {}, h("th", { scope: "row" }, "mean height"), comparison.champions.map((c) => cell(c, (x) => metres(x.mean_height)))),
      terms.map((t) => h("tr", {}, h("th", { scope: "row" }, `term ${t}`), comparison.champions.map((c) => cell(c, (x) => number(x.terms[t], 4))))),
      h("tr", {}, h("th", { scope: "row" }, "replay"), comparison.champions.map((c, i) => h("td", {},
        c && c.video ? h("video", { src: `/runs/${comparison.runs[i].id}/champion/video`, controls: true, muted: true, preload: "metadata", class: "compare-video" })
          : h("span", { class: "muted" }, c ? "not rendered" : "no champion")))))));
}

export function compareView(root, query) {
  const axis = query.get("axis") === "evaluations" ? "evaluations" : "generation";
  const params = new URLSearchParams();
  if (query.get("experiment")) params.set("experiment", query.get("experiment"));
  else params.set("runs", query.get("runs") || "");
  const title = h("h1", {}, "Compare runs");
  const notice = h("p", { class: "error", role: "alert", hidden: true });
  const summary = h("p", { class: "muted", id: "compare-summary" }, "Loading…");
  const axisLink = h("a", { href: `#/compare?${params}&axis=${axis === "generation" ? "evaluations" : "generation"}`, id: "compare-axis" },
    axis === "generation" ? "Show against evaluations" : "Show against generations");
  const chartsBox = h("div", { class: "charts", id: "compare-charts" });
  const configBox = h("div");
  const allToggle = h("input", { type: "checkbox", id: "compare-all-keys" });
  const championsBox = h("div");
  fill(root, h("p", { class: "crumbs" }, h("a", { href: "#/runs" }, "← All runs")),
    h("div", { class: "page-head" }, title, axisLink), notice, summary, chartsBox,
    h("h2", {}, "Configs"), h("label", { class: "inline" }, allToggle, " show every key, not only those that differ"), configBox,
    h("h2", {}, "Champions"), championsBox);
  document.title = "Compare · gaitlab";
  const charts = [];
  const controller = new AbortController();
  (async () => {
    try {
      const comparison = await api(`/compare?${params}`, { signal: controller.signal });
      const uPlot = await loadChartLibrary();
      const ids = comparison.runs.map((r) => `#${r.id}`).join(", ");
      const differing = comparison.differing.filter((k) => k !== "seed" && k !== "name");
      summary.textContent = `${comparison.runs.length} runs (${ids}); the band is min–max over them, the black line their mean. `
        + (differing.length ? `Configs differ in ${differing.join(", ")}.` : "Same config but for the seed (an experiment).");
      for (const [metric, label] of METRICS) {
        charts.push(overlay(chartsBox, uPlot, `compare-${metric}`, label, comparison, metric, axis));
      }
      const showConfig = () => fill(configBox, configTable(comparison, allToggle.checked));
      allToggle.addEventListener("change", showConfig);
      showConfig();
      fill(championsBox, championsTable(comparison));
    } catch (error) {
      if (error.name === "AbortError") return;
      notice.hidden = false;
      notice.textContent = `Could not compare: ${error.message}`;
      summary.textContent = "";
    }
  })();
  return { dispose: () => { controller.abort(); charts.forEach((c) => c?.destroy()); } };
}

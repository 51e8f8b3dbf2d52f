// One run, live: progress, the curves over generations, the champion, pause/resume/cancel.
// Polls every second; generations come incrementally with ?since=N, so nothing reloads.

import { api } from "./api.js";
import { ChampionPanel } from "./champion.js";
import { SeriesChart, loadChartLibrary, renderLog } from "./charts.js";
import { h, fill } from "./dom.js";
import { TERMINAL, duration, integer, metres, number, simulatedRate, when } from "./format.js";
import { Poller } from "./poller.js";
import { progress, statusBadge } from "./runs.js";
import { GenerationSeries } from "./series.js";
import { waitingNotice } from "./waiting.js";

const PAGE = 1000;  // generations per request (the API allows up to 10000)
const ACTIONS = [
  ["pause", "Pause", new Set(["queued", "running"])],
  ["resume", "Resume", new Set(["paused"])],
  ["cancel", "Cancel", new Set(["queued", "running", "paused"])],
];
const BEST = "#2563eb";
const MEAN = "#d97706";
const WORST = "#dc2626";

/** Under the EA-s chart: how many orphans generation `i` had, and that they are left out. */
function orphanNote(series, i, penalty) {
  const generation = series.columns.generation[i];
  if (generation === undefined) return null;
  const orphans = series.columns.orphans_s[i];
  if (orphans === null || orphans === undefined) return `Generation ${generation}: mean and worst over the linked genomes.`;
  if (orphans === 0) return `Generation ${generation}: no orphans, every EA-s genome is linked.`;
  const cost = penalty === null ? "a penalty" : `a penalty of ${number(penalty)}`;
  const known = series.columns.mean_s_linked[i] !== null;
  return `Generation ${generation}: ${orphans} orphan${orphans === 1 ? "" : "s"} (no EA-f partner: its best plus ${cost}), `
    + (known ? "left out of the mean and the worst." : "and the mean and worst without them are not stored.");
}

export function runView(root, runId) {
  const series = new GenerationSeries();
  let penalty = null;  // the run's orphan penalty, for the EA-s chart's note
  const title = h("h1", {}, `Run ${runId}`);
  const badge = h("span");
  const buttons = ACTIONS.map(([action, label]) => h("button", {
    type: "button", class: action === "cancel" ? "danger" : "secondary", disabled: true,
    dataset: { action }, "aria-label": `${label} run ${runId}`,
  }, label));
  // Two notices: the poller's (hidden again by the next good poll) and the buttons'
  // (stays until the next action succeeds), so a refused change is never hidden by the
  // once-a-second refresh.
  const notice = h("p", { class: "error", role: "alert", hidden: true });
  const waiting = h("div", { id: "run-waiting" });
  const actionNotice = h("p", { class: "error", role: "alert", hidden: true, id: "action-problem" });
  const factsBox = h("dl", { class: "facts run-facts", "aria-live": "off" });
  const tagsInput = h("input", { id: "run-tags", type: "text", autocomplete: "off", placeholder: "seeds crab" });
  const noteInput = h("textarea", { id: "run-note", rows: 2, placeholder: "what this run is for" });
  const saveLabels = h("button", { type: "button", class: "secondary", id: "save-labels" }, "Save tags and note");
  const labelsNote = h("p", { class: "muted small", id: "labels-state", "aria-live": "polite" });
  let labelsShown = false;
  const again = h("a", { class: "button secondary", id: "run-again", href: `#/runs?again=${runId}` }, "Run again with these settings");
  const seeds = h("a", { class: "button secondary", id: "compare-seeds", href: `#/compare?experiment=${runId}` }, "Compare with its seeds");
  const remove = h("button", { type: "button", class: "danger", id: "delete-run", disabled: true }, "Delete");
  const downloads = h("div", { class: "downloads", role: "group", "aria-label": "Download the data" },
    [["generations", "csv"], ["generations", "jsonl"], ["evaluations", "csv"], ["evaluations", "jsonl"]].map(([what, fmt]) =>
      h("a", { class: "button secondary", href: `/runs/${runId}/${what}.${fmt}`, download: "", dataset: { download: `${what}.${fmt}` } },
        `${what[0].toUpperCase()}${what.slice(1)} (${fmt.toUpperCase()})`)));
  const chartsBox = h("div", { class: "charts" });
  const chartsNote = h("p", { class: "muted", hidden: true }, "");
  fill(root,
    h("p", { class: "crumbs" }, h("a", { href: "#/runs" }, "← All runs")),
    h("div", { class: "page-head" }, h("div", { class: "title" }, title, badge),
      h("div", { class: "actions", role: "group", "aria-label": "Run controls" }, buttons)),
    notice, actionNotice, waiting,
    h("section", { class: "card" }, factsBox),
    h("section", { class: "card labels", "aria-label": "Tags and note" },
      h("div", { class: "field" }, h("label", { for: "run-tags" }, "Tags (space-separated)"), tagsInput),
      h("div", { class: "field" }, h("label", { for: "run-note" }, "Note"), noteInput),
      h("div", {}, saveLabels, labelsNote)),
    h("div", { class: "actions run-more" }, again, seeds, downloads, remove),
    h("h2", {}, "Over the generations"), chartsNote, chartsBox);
  const charts = {
    f: new SeriesChart(chartsBox, {
      id: "chart-fitness-f", title: "EA-f fitness (programs)", unit: "m", yLabel: "fitness (m, log)", log: true,
      series: [{ label: "best", color: BEST }, { label: "mean", color: MEAN }, { label: "worst", color: WORST, dash: [6, 4] }],
    }),
    // An orphan's fitness is its remembered best plus a penalty of 1000: averaged in, the
    // mean and the worst would leap between ~5 and ~1000. They are over the linked genomes.
    s: new SeriesChart(chartsBox, {
      id: "chart-fitness-s", title: "EA-s fitness (sync)", unit: "m", yLabel: "fitness (m, log)", log: true,
      series: [{ label: "best", color: BEST }, { label: "mean (linked)", color: MEAN }, { label: "worst (linked)", color: WORST, dash: [6, 4] }],
      note: (i) => orphanNote(series, i, penalty),
    }),
    links: new SeriesChart(chartsBox, {
      id: "chart-links", title: "EA-s genomes linked and orphaned", unit: "genomes", yLabel: "genomes",
      series: [{ label: "linked", color: "#16a34a", stepped: true }, { label: "orphaned", color: "#dc2626", stepped: true }],
    }),
    size: new SeriesChart(chartsBox, {
      id: "chart-size", title: "Tree size (bloat)", unit: "nodes", yLabel: "nodes per tree",
      series: [{ label: "mean", color: "#7c3aed" }, { label: "largest", color: "#a78bfa", dash: [6, 4] }],
    }),
    evals: new SeriesChart(chartsBox, {
      id: "chart-evaluations", title: "Evaluations per generation", unit: "evaluations", yLabel: "evaluations",
      series: [{ label: "evaluations", color: "#64748b", bars: true }, { label: "cache hits", color: "#16a34a", bars: true }],
    }),
    seconds: new SeriesChart(chartsBox, {
      id: "chart-seconds", title: "Wall time per generation", unit: "s", yLabel: "s",
      series: [{ label: "wall time", color: "#0891b2" }],
    }),
  };
  loadChartLibrary().then((uPlot) => {
    if (uPlot) return;
    chartsNote.hidden = false;
    chartsNote.textContent = "Charts are unavailable: the chart library (uPlot) is not installed "
      + "on the server (run `npm ci`). The numbers below still update.";
  });
  const champion = new ChampionPanel(runId);
  root.append(champion.element);
  let championGeneration = null;  // the champion shown is that of this generation count...
  let championStatus = null;      // ...and this status (a finished run renders its video)

  function showRun(r) {
    penalty = r.config?.evolution?.sync?.orphan_penalty ?? null;
    title.textContent = r.name;
    title.append(h("span", { class: "muted id" }, ` #${r.id}`));
    fill(badge, statusBadge(r.status));
    document.title = `${r.name} · gaitlab`;
    for (const [i, [, , allowed]] of ACTIONS.entries()) buttons[i].disabled = !allowed.has(r.status);
    const pairs = [
      ["Progress", h("span", { id: "run-generation" }, progress(r))],
      ["Best fitness", h("span", { id: "run-best" }, metres(r.best_fitness, 4))],
      ["Evaluations", `${integer(r.evaluations_done)} (${integer(r.cache_hits)} cache hits)`],
      ["Speed", h("span", {
        id: "run-speed",
        title: `pair evaluations simulated per second of driving time; the ${integer(r.cache_hits)} cache hits cost no simulation and are not counted`,
      }, simulatedRate(r.simulated_per_second))],
      ["Simulator time", h("span", { id: "run-simulated", title: "compute time summed over the evaluations (not the episodes' simulated seconds)" },
        `${duration(r.eval_seconds)} of compute`)],
      ["Started", when(r.timings.started_at)],
      ["Duration", duration(r.timings.duration_seconds)],
      ["Preset", r.preset || "config"],
      ["Seed", String(r.seed)],
    ];
    if (r.reason) pairs.push(["Reason", r.reason]);
    if (!labelsShown) {  // once: a poll never overwrites what the reader is typing
      labelsShown = true;
      tagsInput.value = (r.tags || []).join(" ");
      noteInput.value = r.note || "";
    }
    remove.disabled = r.status === "running";
    if (r.lease_owner) pairs.push(["Coordinator", r.lease_owner]);
    fill(factsBox, pairs.map(([k, v]) => h("div", {}, h("dt", {}, k), h("dd", {}, v))));
  }

  function draw() {
    const start = performance.now();
    charts.f.setData(series.data("best_f", "mean_f", "worst_f"));
    charts.s.setData(series.data("best_s", "mean_s_linked", "worst_s_linked"));
    charts.size.setData(series.data("size_mean", "size_max"));
    charts.evals.setData(series.data("evaluations", "cache_hits"));
    charts.seconds.setData(series.data("seconds"));
    charts.links.setData(series.data("linked", "orphans"));
    // uPlot draws in a microtask: a task queued now runs once every chart is drawn.
    setTimeout(() => {
      const entry = { id: "generation-charts", points: series.length, ms: performance.now() - start };
      const at = renderLog.findIndex((e) => e.id === entry.id);
      if (at >= 0) renderLog[at] = entry; else renderLog.push(entry);
    }, 0);
  }

  async function poll(signal) {
    const r = await api(`/runs/${runId}`, { signal });
    let added = 0;
    for (;;) {
      const since = series.last === null ? "" : `&since=${series.last}`;
      const page = await api(`/runs/${runId}/generations?limit=${PAGE}${since}`, { signal });
      added += series.add(page.items);
      if (page.items.length < PAGE) break;
    }
    showRun(r);
    notice.hidden = true;
    // Only a run that waits for a coordinator can be stranded without one.
    if (r.status === "queued" || r.status === "running") {
      fill(waiting, waitingNotice(await api("/coordinators", { signal }), r.id));
    } else {
      fill(waiting);
    }
    if (added) {
      await loadChartLibrary();  // so the first draw (and its timing) is the real one
      draw();
    }
    if (r.generation === 0) champion.none(r.status);
    if (r.generation > 0 && (r.generation !== championGeneration || r.status !== championStatus)) {
      const best = await api(`/runs/${runId}/champion`, { signal });
      championGeneration = r.generation;
      championStatus = r.status;
      await champion.update(best, r.status, signal, r.config.sim.duration);
    }
    return !TERMINAL.has(r.status) || added > 0;
  }

  const poller = new Poller(poll, 1000, (error) => {
    notice.hidden = false;
    notice.textContent = error.status === 404 ? `There is no run ${runId}.` : `Could not update: ${error.message}`;
  });
  buttons.forEach((button) => button.addEventListener("click", async () => {
    const action = button.dataset.action;
    if (action === "cancel" && !window.confirm(`Cancel run ${runId} for good? Its results so far stay readable.`)) return;
    button.disabled = true;
    try {
      showRun(await api(`/runs/${runId}/${action}`, { method: "POST", body: {} }));
      actionNotice.hidden = true;
    } catch (error) {
      actionNotice.hidden = false;
      actionNotice.textContent = `Could not ${action} the run: ${error.message}`;
    }
    poller.now();
  }));
  // Typing before the first load must not be overwritten by it.
  for (const input of [tagsInput, noteInput]) input.addEventListener("input", () => { labelsShown = true; });
  saveLabels.addEventListener("click", async () => {
    const tags = tagsInput.value.split(/[\s,]+/).filter(Boolean);
    const note = noteInput.value.trim() || null;
    try {
      const r = await api(`/runs/${runId}`, { method: "PATCH", body: { tags, note } });
      labelsNote.textContent = `Saved: ${r.tags.length ? r.tags.join(", ") : "no tags"}.`;
      actionNotice.hidden = true;
    } catch (error) {
      actionNotice.hidden = false;
      actionNotice.textContent = `Could not save the tags and note: ${error.message}`;
    }
  });
  remove.addEventListener("click", async () => {
    if (!window.confirm(`Delete run ${runId} and all its data? This cannot be undone.`)) return;
    try {
      await api(`/runs/${runId}`, { method: "DELETE" });
      location.hash = "#/runs";
    } catch (error) {
      actionNotice.hidden = false;
      actionNotice.textContent = `Could not delete the run: ${error.message}`;
    }
  });
  poller.start();
  return {
    dispose() {
      poller.stop();
      Object.values(charts).forEach((c) => c.dispose());
      champion.dispose();
    },
  };
}

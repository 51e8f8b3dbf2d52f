// The runs page: every run, a status filter, and the new-run form (newrun.js).

import { api } from "./api.js";
import { h, fill } from "./dom.js";
import { STATUSES, duration, integer, metres, rate, when } from "./format.js";
import { newRunForm } from "./newrun.js";
import { Poller } from "./poller.js";

const PAGE = 50;

export function statusBadge(status, reason = null) {
  return h("span", { class: `badge status-${status}`, title: reason || null }, status);
}

export function progress(run) {
  const share = run.generations_total ? Math.min(run.generation / run.generations_total, 1) : 0;
  return h("span", { class: "progress-cell" },
    h("span", { class: "generation" }, `${run.generation} / ${run.generations_total}`),
    h("progress", {
      max: 1, value: share, "aria-label": `generation ${run.generation} of ${run.generations_total}`,
    }));
}

function row(run) {
  const cells = [
    ["Run", h("a", { href: `#/runs/${run.id}`, class: "run-link" }, run.name, h("span", { class: "muted id" }, ` #${run.id}`))],
    ["Preset", run.preset || "config"],
    ["Status", statusBadge(run.status, run.reason)],
    ["Generation", progress(run)],
    ["Best fitness", metres(run.best_fitness)],
    ["Speed", rate(run.evaluations_per_second)],
    ["Started", when(run.timings.started_at)],
    ["Duration", duration(run.timings.duration_seconds)],
  ];
  return h("tr", { dataset: { run: String(run.id), status: run.status } },
    cells.map(([label, value]) => h("td", { dataset: { label } }, value)));
}

export function runsView(root, query) {
  const status = STATUSES.includes(query.get("status")) ? query.get("status") : "";
  let offset = Math.max(Number.parseInt(query.get("offset") || "0", 10) || 0, 0);
  const filter = h("select", { id: "status-filter", name: "status" },
    h("option", { value: "" }, "all statuses"),
    STATUSES.map((s) => h("option", { value: s, selected: s === status }, s)));
  filter.addEventListener("change", () => {
    location.hash = filter.value ? `#/runs?status=${filter.value}` : "#/runs";
  });
  const body = h("tbody");
  const summary = h("p", { class: "muted", id: "runs-summary", "aria-live": "polite" }, "Loading runs…");
  const newer = h("button", { type: "button", class: "secondary", disabled: true }, "← Newer");
  const older = h("button", { type: "button", class: "secondary", disabled: true }, "Older →");
  const problem = h("p", { class: "error", role: "alert", hidden: true });
  const details = h("details", { class: "card new-run", id: "new-run" },
    h("summary", {}, h("h2", {}, "New run")));
  const table = h("div", { class: "table-wrap" },
    h("table", { class: "runs responsive", "aria-label": "Runs" },
      h("thead", {}, h("tr", {}, ["Run", "Preset", "Status", "Generation", "Best fitness",
        "Speed", "Started", "Duration"].map((c) => h("th", { scope: "col" }, c)))),
      body));
  fill(root,
    h("div", { class: "page-head" }, h("h1", {}, "Runs"),
      h("label", { class: "inline" }, "Show ", filter)),
    details, problem, table,
    h("div", { class: "pager" }, newer, summary, older));

  const form = newRunForm((created) => { location.hash = `#/runs/${created.id}`; });
  details.append(form.element);
  let first = true;

  async function refresh(signal) {
    const params = new URLSearchParams({ offset: String(offset), limit: String(PAGE) });
    if (status) params.set("status", status);
    const page = await api(`/runs?${params}`, { signal });
    problem.hidden = true;
    fill(body, page.items.map(row));
    if (!page.items.length) {
      body.append(h("tr", {}, h("td", { colspan: 8, class: "empty" },
        status ? `No ${status} runs.` : "No runs yet: start one with the form above.")));
    }
    const end = offset + page.items.length;
    summary.textContent = page.total
      ? `Runs ${offset + 1}–${end} of ${page.total}${status ? ` (${status})` : ""}, newest first`
      : "";
    newer.disabled = offset === 0;
    older.disabled = end >= page.total;
    if (first) {
      first = false;
      if (page.total === 0 && !status) details.open = true;
    }
  }

  const poller = new Poller(refresh, 2000, (error) => {
    problem.hidden = false;
    problem.textContent = `Could not load the runs: ${error.message}`;
  });
  newer.addEventListener("click", () => { offset = Math.max(offset - PAGE, 0); poller.now(); });
  older.addEventListener("click", () => { offset += PAGE; poller.now(); });
  poller.start();
  return { dispose: () => { poller.stop(); form.dispose(); } };
}

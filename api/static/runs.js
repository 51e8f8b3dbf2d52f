// The runs page: every run, filters (status, name, tag, preset, task, robot, dates),
// selecting runs to compare or delete, and the new-run form (newrun.js).

import { api } from "./api.js";
import { h, fill } from "./dom.js";
import { STATUSES, duration, metres, simulatedRate, when } from "./format.js";
import { newRunForm } from "./newrun.js";
import { Poller } from "./poller.js";
import { waitingNotice } from "./waiting.js";

const PAGE = 50;

export function statusBadge(status, reason = null) {
  return h("span", { class: `badge status-${status}`, title: reason || null }, status);
}

export function progress(run) {
  // A run with an evaluation budget (the synchronisation runs) ends on it, long before its
  // generations run out: its bar counts evaluations.
  const budget = run.evaluations_budget;
  const [done, total, unit] = budget
    ? [Math.min(run.evaluations_done, budget), budget, "evaluations"]
    : [run.generation, run.generations_total, "generation"];
  const share = total ? Math.min(done / total, 1) : 0;
  return h("span", { class: "progress-cell" },
    h("span", { class: "generation" }, budget ? `${done} / ${total} evals` : `${done} / ${total}`),
    h("progress", { max: 1, value: share, "aria-label": `${unit} ${done} of ${total}` }));
}

const FILTERS = [
  // Labels unlike the new-run form's (Preset, Name, ...), so each label names one input.
  ["name", "Search", "text"], ["tag", "Tag", "text"], ["preset", "Made from", "text"],
  ["task", "Task", "text"], ["robot", "Robot", "text"],
  ["created_after", "Created from", "date"], ["created_before", "Created before", "date"],
];

function row(run, selected) {
  const box = h("input", { type: "checkbox", class: "pick", "aria-label": `Select run ${run.id}`, checked: selected.has(run.id) });
  box.addEventListener("change", () => { if (box.checked) selected.add(run.id); else selected.delete(run.id); box.dispatchEvent(new CustomEvent("picked", { bubbles: true })); });
  const cells = [
    ["", box],
    ["Run", h("span", {}, h("a", { href: `#/runs/${run.id}`, class: "run-link" }, run.name, h("span", { class: "muted id" }, ` #${run.id}`)),
      " ", (run.tags || []).map((t) => h("span", { class: "tag" }, t)))],
    ["Preset", run.preset || "config"],
    ["Status", statusBadge(run.status, run.reason)],
    ["Progress", progress(run)],
    ["Best fitness", metres(run.best_fitness)],
    ["Speed", h("span", { class: "speed", title: "pair evaluations simulated per second of driving time (cache hits not counted)" },
      simulatedRate(run.simulated_per_second))],
    ["Started", when(run.timings.started_at)],
    ["Duration", duration(run.timings.duration_seconds)],
  ];
  return h("tr", { dataset: { run: String(run.id), status: run.status } },
    cells.map(([label, value]) => h("td", { dataset: { label } }, value)));
}

export function runsView(root, query) {
  const status = STATUSES.includes(query.get("status")) ? query.get("status") : "";
  const criteria = Object.fromEntries(FILTERS.map(([key]) => [key, query.get(key) || ""]));
  const selected = new Set();
  const inputs = FILTERS.map(([key, label, type]) => {
    const input = h("input", { id: `filter-${key}`, name: key, type, value: criteria[key], autocomplete: "off" });
    return [key, input, h("label", { class: "field" }, label, input)];
  });
  const filters = h("form", { class: "run-filters", id: "run-filters", "aria-label": "Find runs" },
    inputs.map(([, , el]) => el), h("button", { type: "submit", class: "secondary" }, "Find"));
  filters.addEventListener("submit", (event) => {
    event.preventDefault();
    const next = new URLSearchParams();
    if (status) next.set("status", status);
    for (const [key, input] of inputs) if (input.value.trim()) next.set(key, input.value.trim());
    location.hash = `#/runs${next.toString() ? `?${next}` : ""}`;
  });
  const compareButton = h("button", { type: "button", class: "secondary", id: "compare-selected", disabled: true }, "Compare selected");
  const deleteButton = h("button", { type: "button", class: "danger", id: "delete-selected", disabled: true }, "Delete selected");
  const bulkNote = h("span", { class: "muted", id: "bulk-state", "aria-live": "polite" });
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
  const waiting = h("div", { id: "runs-waiting" });
  const details = h("details", { class: "card new-run", id: "new-run" },
    h("summary", {}, h("h2", {}, "New run")));
  const table = h("div", { class: "table-wrap" },
    h("table", { class: "runs responsive", "aria-label": "Runs" },
      h("thead", {}, h("tr", {}, ["", "Run", "Preset", "Status", "Progress", "Best fitness",
        "Speed", "Started", "Duration"].map((c) => h("th", { scope: "col" }, c)))),
      body));
  fill(root,
    h("div", { class: "page-head" }, h("h1", {}, "Runs"),
      h("label", { class: "inline" }, "Show ", filter)),
    waiting, details, filters, problem, h("div", { class: "bulk" }, compareButton, deleteButton, bulkNote), table,
    h("div", { class: "pager" }, newer, summary, older));

  const again = /^\d+$/.test(query.get("again") || "") ? Number(query.get("again")) : null;
  const form = newRunForm((created) => { location.hash = `#/runs/${created.id}`; }, { again });
  if (again) details.open = true;
  const picked = () => {
    compareButton.disabled = selected.size < 1;
    deleteButton.disabled = selected.size < 1;
    bulkNote.textContent = selected.size ? `${selected.size} selected` : "";
  };
  body.addEventListener("picked", picked);
  compareButton.addEventListener("click", () => {
    location.hash = `#/compare?runs=${[...selected].sort((a, b) => a - b).join(",")}`;
  });
  deleteButton.addEventListener("click", async () => {
    const ids = [...selected];
    if (!window.confirm(`Delete ${ids.length} run(s) and all their data? This cannot be undone.`)) return;
    try {
      const result = await api("/runs", { method: "DELETE", body: { ids } });
      selected.clear();
      picked();
      bulkNote.textContent = `Deleted ${result.deleted.length}`
        + (result.running.length ? `; refused (running): ${result.running.join(", ")}` : "");
      problem.hidden = true;
    } catch (error) {
      problem.hidden = false;
      problem.textContent = `Could not delete: ${error.message}`;
    }
    poller.now();
  });
  details.append(form.element);
  let first = true;

  async function refresh(signal) {
    const params = new URLSearchParams({ offset: String(offset), limit: String(PAGE) });
    if (status) params.set("status", status);
    for (const [key, value] of Object.entries(criteria)) if (value) params.set(key, value);
    const [page, coordinators] = await Promise.all([
      api(`/runs?${params}`, { signal }), api("/coordinators", { signal })]);
    problem.hidden = true;
    fill(waiting, waitingNotice(coordinators));
    fill(body, page.items.map((r) => row(r, selected)));
    if (!page.items.length) {
      body.append(h("tr", {}, h("td", { colspan: 9, class: "empty" },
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

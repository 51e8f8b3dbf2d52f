// The fleet page: RQ workers with state, current job, evaluations and heartbeat; the queue;
// failed jobs with their errors. A worker whose job makes no progress (a straggler its
// coordinator sent a backup of, or a busy worker gone silent) is marked suspect, with why.
// With the local backend there are no workers to list.

import { api } from "./api.js";
import { h, fill } from "./dom.js";
import { ago, duration, integer, when } from "./format.js";
import { Poller } from "./poller.js";

function stateCell(w) {
  const badge = h("span", { class: `badge worker-${w.state}` }, w.state);
  if (!w.suspect) return [badge];
  return [badge, " ",
    h("span", { class: "badge status-failed worker-suspect", title: w.suspect_reason || "" }, "suspect"),
    h("span", { class: "small block suspect-reason" }, w.suspect_reason || "its job makes no progress")];
}

function currentJob(w) {
  if (!w.current_job) return [h("span", { class: "muted" }, "none")];
  const running = w.job_seconds == null ? null : h("span", { class: "muted small block" }, `running ${duration(w.job_seconds)}`);
  return [h("span", { class: "mono small" }, w.current_job), running];
}

function workerRow(w) {
  const cells = [
    ["Worker", h("span", { class: "mono" }, w.name), h("span", { class: "muted small block" }, `${w.hostname || "?"} · pid ${w.pid ?? "?"}`)],
    ["State", ...stateCell(w)],
    ["Current job", ...currentJob(w)],
    ["Evaluations", integer(w.evaluations_done)],
    ["Jobs", `${integer(w.successful_jobs)} done, ${integer(w.failed_jobs)} failed`],
    ["Working", duration(w.working_seconds)],
    ["Heartbeat", h("time", { datetime: w.last_heartbeat || "", title: when(w.last_heartbeat) }, ago(w.last_heartbeat))],
  ];
  const data = { worker: w.name };
  if (w.suspect) data.suspect = "true";
  return h("tr", { dataset: data, class: w.suspect ? "suspect" : null }, cells.map(([label, ...v]) => h("td", { dataset: { label } }, v)));
}

function failedItem(job) {
  return h("li", { class: "failed-job" },
    h("p", {}, h("span", { class: "mono" }, job.id), h("span", { class: "muted" }, ` · ${when(job.ended_at)}`)),
    job.description ? h("p", { class: "muted small mono" }, job.description) : null,
    h("pre", { class: "error-text" }, job.error || "no error recorded"));
}

export function fleetView(root) {
  const status = h("div", { class: "card", id: "fleet-status", "aria-live": "polite" }, h("p", { class: "muted" }, "Loading the fleet…"));
  const workers = h("tbody");
  const failed = h("ol", { class: "failed-list" });
  const problem = h("p", { class: "error", role: "alert", hidden: true });
  fill(root,
    h("div", { class: "page-head" }, h("h1", {}, "Fleet")),
    problem, status,
    h("h2", {}, "Workers"),
    h("div", { class: "table-wrap" },
      h("table", { class: "workers responsive", "aria-label": "Workers" },
        h("thead", {}, h("tr", {}, ["Worker", "State", "Current job", "Evaluations", "Jobs", "Working", "Heartbeat"]
          .map((c) => h("th", { scope: "col" }, c)))),
        workers)),
    h("h2", {}, "Failed jobs"), failed);

  async function refresh(signal) {
    const fleet = await api("/fleet", { signal });
    problem.hidden = true;
    const local = fleet.backend === "local";
    fill(status,
      local ? h("p", { class: "notice", id: "fleet-local" }, "Local backend: ", fleet.message || "each coordinator evaluates in its own process pool.") : null,
      h("dl", { class: "facts run-facts" },
        [["Backend", local ? "local process pool" : "RQ (Redis)"], ["Queue", h("span", { class: "mono" }, fleet.queue)],
          ["Queue depth", `${integer(fleet.queue_depth)} jobs waiting`], ["Started", `${integer(fleet.started_jobs)} jobs`],
          ["Workers", integer(fleet.workers.length)],
          ["Suspect", h("span", { id: "fleet-suspects" }, `${integer(fleet.workers.filter((w) => w.suspect).length)} workers`)],
          ["Failed", `${integer(fleet.failed_count)} jobs`]]
          .map(([k, v]) => h("div", {}, h("dt", {}, k), h("dd", {}, v)))));
    fill(workers, fleet.workers.map(workerRow));
    if (!fleet.workers.length) {
      workers.append(h("tr", {}, h("td", { colspan: 7, class: "empty" },
        local ? "No workers: the local backend has none to list." : "No worker is serving this queue.")));
    }
    fill(failed, fleet.failed_jobs.map(failedItem));
    if (!fleet.failed_jobs.length) failed.append(h("li", { class: "muted empty" }, "No failed jobs."));
    else if (fleet.failed_count > fleet.failed_jobs.length) {
      failed.append(h("li", { class: "muted" }, `… and ${fleet.failed_count - fleet.failed_jobs.length} older ones.`));
    }
  }

  const poller = new Poller(refresh, 2000, (error) => {
    problem.hidden = false;
    problem.textContent = error.status === 503 ? `The queue does not answer: ${error.message}` : `Could not load the fleet: ${error.message}`;
  });
  poller.start();
  return { dispose: () => poller.stop() };
}

// Runs that no coordinator takes (GET /coordinators): a warning when none is alive to take
// them, since the API only writes rows and a submitted run would otherwise wait in
// `queued` with nothing on the page saying why.

import { h } from "./dom.js";
import { duration } from "./format.js";

const START = "Start one with `gaitlab scheduler` (or `gaitlab up`).";

function busy(coordinators) {
  const runs = coordinators.alive.filter((lease) => lease.serves_queue).map((lease) => `#${lease.run_id}`);
  return runs.length ? `the coordinators alive are driving ${runs.join(", ")}` : "no coordinator is free";
}

function forRun(coordinators, entry) {
  if (!coordinators.stalled) {
    return h("p", { class: "notice", id: "coordinator-busy" },
      `Waiting for a coordinator for ${duration(entry.seconds)}: ${busy(coordinators)}.`);
  }
  const what = entry.status === "running"
    ? `Its coordinator stopped renewing its lease ${duration(entry.seconds)} ago, and no coordinator is alive to take it over.`
    : `No coordinator is alive to take this run: it has waited ${duration(entry.seconds)} in the queue.`;
  return h("p", { class: "warning", id: "coordinator-warning", role: "alert" }, `${what} ${START}`);
}

function forList(coordinators) {
  const runs = coordinators.waiting;
  const named = runs.slice(0, 3).map((w) => `#${w.id} for ${duration(w.seconds)}`).join(", ");
  const more = runs.length > 3 ? ` and ${runs.length - 3} more` : "";
  const count = `${runs.length} run${runs.length === 1 ? "" : "s"}`;
  if (!coordinators.stalled) {
    return h("p", { class: "notice", id: "coordinator-busy" },
      `${count} wait for a coordinator (${named}${more}): ${busy(coordinators)}.`);
  }
  return h("p", { class: "warning", id: "coordinator-warning", role: "alert" },
    `No coordinator is alive: ${count} wait${runs.length === 1 ? "s" : ""} (${named}${more}). `
    + `Submitted runs stay queued until one runs. ${START}`);
}

/** The notice for the run `runId` (the run page), or for every waiting run (the list); null
 * when nothing waits longer than a lease period. */
export function waitingNotice(coordinators, runId = null) {
  if (runId === null) return coordinators.waiting.length ? forList(coordinators) : null;
  const entry = coordinators.waiting.find((w) => w.id === runId);
  return entry ? forRun(coordinators, entry) : null;
}

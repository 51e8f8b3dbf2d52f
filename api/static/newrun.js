// The new-run form: a preset, its common overrides, free-form key=value lines, and the
// API's 422 messages shown beside the field they name.

import { api, ApiError, newIdempotencyKey } from "./api.js";
import { h, fill } from "./dom.js";

// The common overrides: form field -> the override key the API names in its 422 locations.
const COMMON = [
  { key: "programs.population", label: "EA-f population", unit: "programs", preset: "programs_population" },
  { key: "sync.population", label: "EA-s population", unit: "sync genomes", preset: "sync_population" },
  { key: "generations", label: "Generations", unit: "EA-f generations", preset: "generations" },
];

// Answers after which the same submission is sent again, with its Idempotency-Key.
const TRANSIENT = new Set([502, 503, 504]);
const ATTEMPTS = 3;

function transient(error) {
  return error.name !== "AbortError" && (!(error instanceof ApiError) || TRANSIENT.has(error.status));
}

function pause(ms) {
  return new Promise((resolve) => setTimeout(resolve, ms));
}

/**
 * POST /runs once, however often it must be sent: one Idempotency-Key per submission,
 * the same on every retry (a network failure, a 502/503/504), so the server makes one run.
 */
async function submitOnce(body, key) {
  for (let attempt = 1; ; attempt += 1) {
    try {
      return await api("/runs", { method: "POST", body, headers: { "Idempotency-Key": key } });
    } catch (error) {
      if (!transient(error) || attempt >= ATTEMPTS) throw error;
      await pause(500 * 2 ** (attempt - 1));
    }
  }
}

function fieldId(key) {
  return `field-${key.replace(/[^a-z0-9]+/gi, "-")}`;
}

/** Parse `key=value` lines; values are JSON when they read as JSON, else text. */
export function parseOverrides(text) {
  const overrides = {};
  const problems = [];
  String(text).split("\n").forEach((raw, index) => {
    const line = raw.trim();
    if (!line || line.startsWith("#")) return;
    const at = line.indexOf("=");
    if (at <= 0) {
      problems.push(`line ${index + 1}: "${line}" is not key=value`);
      return;
    }
    const key = line.slice(0, at).trim();
    const value = line.slice(at + 1).trim();
    try {
      overrides[key] = JSON.parse(value);
    } catch {
      overrides[key] = value;
    }
  });
  return { overrides, problems };
}

function field(id, label, input, hint) {
  const error = h("p", { class: "field-error", id: `${id}-error`, role: "alert", hidden: true });
  input.id = id;
  input.setAttribute("aria-describedby", `${id}-error${hint ? ` ${id}-hint` : ""}`);
  return {
    element: h("div", { class: "field" }, h("label", { for: id }, label), input,
      hint ? h("p", { class: "hint", id: `${id}-hint` }, hint) : null, error),
    input,
    error,
  };
}

function flatten(value, prefix = "", out = {}) {
  for (const [key, item] of Object.entries(value)) {
    const path = `${prefix}${key}`;
    if (item && typeof item === "object" && !Array.isArray(item) && Object.keys(item).length) flatten(item, `${path}.`, out);
    else out[path] = item;
  }
  return out;
}

/** The overrides that turn `base` (a preset's config) into `config`, as key=value lines. */
export function overridesBetween(base, config) {
  const from = flatten(base);
  const to = flatten(config);
  return Object.keys(to).filter((k) => k !== "name" && k !== "seed")
    .filter((k) => JSON.stringify(to[k]) !== JSON.stringify(from[k]))
    .map((k) => `${k}=${JSON.stringify(to[k])}`);
}

export function newRunForm(onCreated, { again = null } = {}) {
  const presetSelect = h("select", { name: "preset", required: true }, h("option", { value: "" }, "loading presets…"));
  const fields = {
    preset: field("field-preset", "Preset", presetSelect),
    name: field("field-name", "Name", h("input", { name: "name", type: "text", maxlength: 200, autocomplete: "off" }), "default: the preset's name"),
    seed: field("field-seed", "Seed", h("input", { name: "seed", type: "number", min: 0, step: 1, inputmode: "numeric" }), "empty: the preset's seed"),
  };
  for (const c of COMMON) {
    fields[c.key] = field(fieldId(c.key), c.label, h("input", { name: c.key, type: "number", min: 1, step: 1, inputmode: "numeric" }), c.unit);
  }
  const freeform = field("field-overrides", "Other overrides",
    h("textarea", { name: "overrides", rows: 5, spellcheck: false, placeholder: "sim.duration=5\ntask.posture_weight=0" }),
    "one key=value per line (values are JSON); these win over the fields above");
  fields.overrides = freeform;
  const about = h("p", { class: "preset-about muted", "aria-live": "polite" });
  const formError = h("p", { class: "error", role: "alert", hidden: true });
  const submit = h("button", { type: "submit" }, "Start run");
  const form = h("form", { class: "run-form", novalidate: true, "aria-label": "New run" },
    h("div", { class: "grid" }, fields.preset.element, fields.name.element, fields.seed.element,
      COMMON.map((c) => fields[c.key].element)),
    about, freeform.element, formError, h("div", { class: "actions" }, submit));
  let presets = [];
  // The submission not answered yet: sending the same body again reuses its key.
  let unanswered = null;

  function keyFor(body) {
    const text = JSON.stringify(body);
    if (!unanswered || unanswered.text !== text) unanswered = { text, key: newIdempotencyKey() };
    return unanswered.key;
  }

  function chosen() {
    return presets.find((p) => p.name === presetSelect.value);
  }

  function showPreset() {
    const preset = chosen();
    if (!preset) return;
    about.textContent = `${preset.summary} Robot ${preset.robot}, task ${preset.task_name}.`;
    for (const c of COMMON) fields[c.key].input.value = String(preset[c.preset]);
    const sync = fields["sync.population"].input;
    sync.disabled = !preset.sync_enabled;
    if (!preset.sync_enabled) sync.value = "";
    fields.name.input.placeholder = preset.name;
  }

  function clearErrors() {
    formError.hidden = true;
    for (const f of Object.values(fields)) {
      f.error.hidden = true;
      f.error.textContent = "";
      f.input.removeAttribute("aria-invalid");
    }
  }

  function showError(f, message) {
    f.error.hidden = false;
    f.error.textContent = f.error.textContent ? `${f.error.textContent}; ${message}` : message;
    f.input.setAttribute("aria-invalid", "true");
  }

  /** The body, and which form field each override came from (for the 422 mapping). */
  function build() {
    const preset = chosen();
    const body = { preset: presetSelect.value, overrides: {} };
    const origin = {};
    for (const c of COMMON) {
      const input = fields[c.key].input;
      if (input.disabled || input.value.trim() === "") continue;
      const value = Number(input.value);
      if (preset && value === preset[c.preset]) continue;  // the preset says so already
      body.overrides[c.key] = Number.isFinite(value) ? value : input.value;
      origin[c.key] = c.key;
    }
    const { overrides, problems } = parseOverrides(freeform.input.value);
    for (const [key, value] of Object.entries(overrides)) {
      body.overrides[key] = value;
      origin[key] = "overrides";
    }
    const name = fields.name.input.value.trim();
    if (name) body.name = name;
    const seed = fields.seed.input.value.trim();
    if (seed !== "") body.seed = Number.isInteger(Number(seed)) ? Number(seed) : seed;
    return { body, origin, problems };
  }

  /** Put each 422 item beside the input it names (the problem's `errors`, `loc`: ["body", field, ...]). */
  function showProblems(error, origin) {
    const items = Array.isArray(error.body?.errors) ? error.body.errors : [];
    let placed = 0;
    for (const item of items) {
      const loc = (item.loc || []).map(String);
      const [where, name, key] = loc[0] === "body" ? loc : ["body", ...loc];
      let target = null;
      let message = item.msg;
      if (name === "overrides" && key !== undefined) {
        target = fields[origin[key] || "overrides"];
        if (target === freeform) message = `${key}: ${item.msg}`;
      } else if (name === "overrides") {
        target = freeform;
      } else if (where === "body" && fields[name]) {
        target = fields[name];
      }
      if (target) {
        showError(target, message);
        placed += 1;
      }
    }
    if (placed < items.length || !items.length) {
      formError.hidden = false;
      formError.textContent = error.message;
    }
    const firstBad = form.querySelector("[aria-invalid=true]");
    firstBad?.focus();
  }

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors();
    const { body, origin, problems } = build();
    if (problems.length) {
      problems.forEach((p) => showError(freeform, p));
      freeform.input.focus();
      return;
    }
    submit.disabled = true;
    submit.textContent = "Starting…";
    try {
      const created = await submitOnce(body, keyFor(body));
      unanswered = null;
      onCreated(created);
    } catch (error) {
      if (!transient(error)) unanswered = null;  // answered: a new submission gets a new key
      if (error instanceof ApiError && error.status === 422) showProblems(error, origin);
      else {
        formError.hidden = false;
        formError.textContent = transient(error)
          ? `The run may not have started: ${error.message}. Start run again to retry: it is the same submission and cannot start twice.`
          : `The run was not started: ${error.message}`;
      }
    } finally {
      submit.disabled = false;
      submit.textContent = "Start run";
    }
  });
  presetSelect.addEventListener("change", showPreset);

  const controller = new AbortController();
  api("/presets", { signal: controller.signal }).then((list) => {
    presets = list;
    fill(presetSelect, list.map((p) => h("option", { value: p.name, selected: p.name === "demo" }, p.name)));
    showPreset();
    if (again) return prefill(again);
    return null;
  }).catch((error) => {
    if (error.name === "AbortError") return;
    formError.hidden = false;
    formError.textContent = `Could not load the presets: ${error.message}`;
  });
  /** "Run again": the form set to what run `runId` ran (its preset, seed, and every
   * setting where its config differs from the preset's, as override lines). */
  async function prefill(runId) {
    const run = await api(`/runs/${runId}`, { signal: controller.signal });
    const presetName = presets.some((p) => p.name === run.preset) ? run.preset : "demo";
    const preset = await api(`/presets/${presetName}`, { signal: controller.signal });
    presetSelect.value = presetName;
    showPreset();
    fields.name.input.value = `${run.name} (again)`.slice(0, 200);
    fields.seed.input.value = String(run.seed);
    freeform.input.value = overridesBetween(preset.config, run.config).join("\n");
    about.textContent = `The settings of run ${run.id} (${run.name}); change what you like.`;
  }

  return { element: form, dispose: () => controller.abort() };
}

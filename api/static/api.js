// The REST client of the page: JSON in and out, the bearer token, the token prompt.

const TOKEN_KEY = "gaitlab.apiToken";

/**
 * An HTTP answer that was not 2xx: `status`, the problem-details `body` (RFC 9457: type,
 * title, status, detail, instance; a 422 adds `errors`, each {loc, msg, type}), a message.
 */
export class ApiError extends Error {
  constructor(status, body, message) {
    super(message);
    this.status = status;
    this.body = body;
  }
}

export function savedToken() {
  try {
    return localStorage.getItem(TOKEN_KEY);
  } catch {
    return null;  // storage disabled: the prompt then asks again after a reload
  }
}

export function forgetToken() {
  try {
    localStorage.removeItem(TOKEN_KEY);
  } catch { /* nothing stored */ }
  document.dispatchEvent(new CustomEvent("gaitlab:token"));
}

function saveToken(token) {
  try {
    localStorage.setItem(TOKEN_KEY, token);
  } catch { /* kept for this page only */ }
  memoryToken = token;
  document.dispatchEvent(new CustomEvent("gaitlab:token"));
}

let memoryToken = null;
let prompting = null;

function currentToken() {
  return savedToken() || memoryToken;
}

/** One sentence for an error body: the problem's `detail` (a 422's names every field). */
export function describe(status, body) {
  if (body && typeof body.detail === "string") return body.detail;
  if (body && typeof body.title === "string") return `${body.title} (HTTP ${status})`;
  return `HTTP ${status}`;
}

/** A new Idempotency-Key: a random UUID (crypto.randomUUID needs a secure context). */
export function newIdempotencyKey() {
  if (globalThis.crypto?.randomUUID) return crypto.randomUUID();
  const bytes = crypto.getRandomValues(new Uint8Array(16));
  bytes[6] = (bytes[6] & 0x0f) | 0x40;
  bytes[8] = (bytes[8] & 0x3f) | 0x80;
  const hex = Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
  return `${hex.slice(0, 8)}-${hex.slice(8, 12)}-${hex.slice(12, 16)}-${hex.slice(16, 20)}-${hex.slice(20)}`;
}

/**
 * Ask the reader for the API token (a <dialog> in index.html). Resolves with the token, or
 * null when they give up. Concurrent 401s share one prompt.
 */
function askToken(problem, refused) {
  if (prompting) return prompting;
  const dialog = document.getElementById("token-dialog");
  const form = dialog.querySelector("form");
  const input = dialog.querySelector("#token-input");
  const note = dialog.querySelector("#token-problem");
  note.textContent = problem;
  note.className = refused ? "error" : "muted";
  input.value = "";
  prompting = new Promise((resolve) => {
    const done = (value) => {
      form.removeEventListener("submit", onSubmit);
      dialog.removeEventListener("cancel", onCancel);
      cancel.removeEventListener("click", onCancel);
      if (dialog.open) dialog.close();
      prompting = null;
      resolve(value);
    };
    const onSubmit = (event) => {
      event.preventDefault();
      const token = input.value.trim();
      if (token) done(token);
    };
    const onCancel = (event) => {
      event.preventDefault();
      done(null);
    };
    const cancel = dialog.querySelector("[data-action=cancel]");
    form.addEventListener("submit", onSubmit);
    dialog.addEventListener("cancel", onCancel);
    cancel.addEventListener("click", onCancel);
    dialog.showModal();
    input.focus();
  });
  return prompting;
}

async function send(path, { method, body, signal, headers: extra }) {
  const headers = { Accept: "application/json, application/problem+json", ...extra };
  const token = currentToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const init = { method, headers, signal };
  if (body !== undefined) init.body = JSON.stringify(body);
  return { response: await fetch(path, init), token };
}

/**
 * `method path` with a JSON body; resolves with the parsed JSON (null for 204), throws
 * ApiError otherwise. On a 401 the reader is asked for the token (once; again only when the
 * server refuses the one given) and the request is repeated with it (same headers, so an
 * Idempotency-Key goes again with it). `askToken: false` throws the 401 instead.
 */
export async function api(path, { method = "GET", body, signal, headers, askToken: ask = true } = {}) {
  for (;;) {
    const { response, token } = await send(path, { method, body, signal, headers });
    if (response.status === 204) return null;
    const data = await response.json().catch(() => null);
    if (response.ok) return data;
    if (response.status === 401 && !ask) throw new ApiError(401, data, describe(401, data));
    if (response.status === 401) {
      const reason = describe(401, data);
      const problem = token
        ? `Wrong token: the server refused it (${reason}). Enter the right one.`
        : "This server needs its API token (GAITLAB_API_TOKEN) to change runs.";
      if (token) forgetToken();
      const given = await askToken(problem, Boolean(token));
      if (given) {
        saveToken(given);
        continue;
      }
      throw new ApiError(401, data, "No API token given: nothing was changed.");
    }
    throw new ApiError(response.status, data, describe(response.status, data));
  }
}

/** GET that resolves with the raw Response (the video: 200 MP4, else JSON). */
export function fetchRaw(path, { signal } = {}) {
  return fetch(path, { signal });
}

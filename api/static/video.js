// The champion's replay. POST /champion/video starts a worker rendering it (a change: the
// token is asked for as for the others); GET answers 202 while it renders, then the MP4,
// and 404 when none was started. The panel says "rendering…", asks again after
// Retry-After, then plays it.

import { api, ApiError, fetchRaw } from "./api.js";
import { h, fill } from "./dom.js";
import { TERMINAL, number } from "./format.js";

export class VideoPanel {
  constructor(runId) {
    this.runId = runId;
    this.key = null;        // the champion (updated_at) the shown video belongs to
    this.handled = null;    // the champion last offered, fetched or failed
    this.state = "idle";
    this.episode = null;    // s: the run's episode length, which the video replays whole
    this.url = null;
    this.controller = null;
    this.body = h("div", { class: "video-body", "aria-live": "polite" });
    this.element = h("section", { class: "card video-card", "aria-labelledby": "video-title" },
      h("h3", { id: "video-title" }, "Replay"), this.body);
  }

  /** Called with each fresh champion, the run's status and its episode length (s). */
  update(champion, status, episodeSeconds = null) {
    this.episode = episodeSeconds;
    const key = champion.updated_at;
    // A run still going makes new champions: render on request, not for every one of them.
    const auto = TERMINAL.has(status) || status === "paused";
    if (key === this.handled && !(auto && this.state === "offered")) return;
    this.handled = key;
    if (auto) {
      this.load(key);
    } else {
      this.state = "offered";
      this.offer(key);
    }
  }

  offer(key, note = null) {
    const button = h("button", { type: "button", class: "secondary", onclick: () => this.load(key, { start: true }) },
      this.key ? "Render the newer champion" : "Render the replay video");
    const text = note || (this.key
      ? "A newer champion was found since this video was rendered."
      : `A worker renders the champion's ${this.length()}replay on request (the run is still going).`);
    const parts = [h("p", { class: "muted" }, text), button];
    if (this.key) {
      this.body.querySelector(".video-offer")?.remove();
      this.body.append(h("div", { class: "video-offer" }, parts));
    } else {
      fill(this.body, h("div", { class: "video-offer" }, parts));
    }
  }

  /**
   * Show the champion's video: GET it; when none was started (404), POST to start it (with
   * `start`, at once). Without `start` a 401 is not prompted for: the page then offers the
   * button, so that reading a finished run never pops up the token dialog by itself.
   */
  async load(key, { start = false } = {}) {
    this.controller?.abort();
    const controller = new AbortController();
    this.controller = controller;
    const { signal } = controller;
    this.handled = key;
    this.state = "loading";
    const status = h("p", { class: "rendering" }, h("span", { class: "spinner", "aria-hidden": "true" }), "rendering…");
    fill(this.body, status);
    const path = `/runs/${this.runId}/champion/video`;
    const render = (ask) => api(path, { method: "POST", signal, askToken: ask });
    try {
      if (start) await render(true);
      let started = start;
      for (;;) {
        const response = await fetchRaw(path, { signal });
        if (response.status === 202) {
          const info = await response.json().catch(() => ({}));
          const wait = Number(response.headers.get("Retry-After") || info.retry_after || 2);
          await sleep(Math.min(Math.max(wait, 1), 10) * 1000, signal);
          continue;
        }
        if (response.status === 404 && !started) {
          const info = await response.json().catch(() => ({}));
          if (!String(info.detail || "").includes("POST")) {  // no run, or no champion
            this.failed(key, info.detail || "HTTP 404", 404);
            return;
          }
          started = true;
          await render(false);
          continue;
        }
        if (!response.ok) {
          const info = await response.json().catch(() => ({}));
          this.failed(key, info.error || info.detail || `HTTP ${response.status}`, response.status);
          return;
        }
        const blob = await response.blob();
        this.show(key, blob);
        return;
      }
    } catch (error) {
      if (error.name === "AbortError") return;
      if (error instanceof ApiError && error.status === 401 && !start) {
        this.state = "offered";
        this.offer(key, "Rendering the replay is a change: this server asks for its API token first.");
        return;
      }
      this.failed(key, error.message, error.status || 0);
    }
  }

  show(key, blob) {
    if (this.url) URL.revokeObjectURL(this.url);
    this.url = URL.createObjectURL(blob);
    this.key = key;
    this.state = "ready";
    const video = h("video", {
      src: this.url, controls: true, muted: true, loop: true, playsinline: true,
      preload: "auto", id: "champion-video", "aria-label": "Replay of the champion walking",
    });
    video.muted = true;
    const download = h("a", { href: this.url, download: `run-${this.runId}-champion.mp4`, class: "button secondary" }, "Download MP4");
    const about = h("p", { class: "muted small", id: "video-about" },
      this.episode === null ? "The champion's episode, replayed." : `The champion's whole ${this.length()}episode, replayed.`);
    fill(this.body, video, about, h("div", { class: "actions" }, download));
  }

  /** "3 s " for a run of 3 s episodes (SimConfig.duration), "" when unknown. */
  length() {
    return Number.isFinite(this.episode) ? `${number(this.episode, 3)}\u00a0s ` : "";
  }

  failed(key, message, status) {
    this.state = "failed";
    const again = h("button", { type: "button", class: "secondary", onclick: () => this.load(key, { start: true }) }, "Try again");
    const what = status === 502 ? "Rendering failed" : "The video is not available";
    fill(this.body, h("p", { class: "error" }, `${what}: ${message}`), again);
  }

  dispose() {
    this.controller?.abort();
    if (this.url) URL.revokeObjectURL(this.url);
  }
}

function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    const timer = setTimeout(resolve, ms);
    signal.addEventListener("abort", () => {
      clearTimeout(timer);
      reject(new DOMException("aborted", "AbortError"));
    }, { once: true });
  });
}

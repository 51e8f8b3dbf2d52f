// The champion's replay: GET /champion/video answers 202 while a worker renders it, then
// the MP4. The panel says "rendering…", asks again after Retry-After, then plays it.

import { fetchRaw } from "./api.js";
import { h, fill } from "./dom.js";
import { TERMINAL } from "./format.js";

export class VideoPanel {
  constructor(runId) {
    this.runId = runId;
    this.key = null;        // the champion (updated_at) the shown video belongs to
    this.handled = null;    // the champion last offered, fetched or failed
    this.state = "idle";
    this.url = null;
    this.controller = null;
    this.body = h("div", { class: "video-body", "aria-live": "polite" });
    this.element = h("section", { class: "card video-card", "aria-labelledby": "video-title" },
      h("h3", { id: "video-title" }, "Replay"), this.body);
  }

  /** Called with each fresh champion and the run's status. */
  update(champion, status) {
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

  offer(key) {
    const button = h("button", { type: "button", class: "secondary", onclick: () => this.load(key) },
      this.key ? "Render the newer champion" : "Render the replay video");
    const note = this.key
      ? "A newer champion was found since this video was rendered."
      : "A worker renders the champion's 10 s replay on request (the run is still going).";
    const parts = [h("p", { class: "muted" }, note), button];
    if (this.key) {
      this.body.querySelector(".video-offer")?.remove();
      this.body.append(h("div", { class: "video-offer" }, parts));
    } else {
      fill(this.body, h("div", { class: "video-offer" }, parts));
    }
  }

  async load(key, retry = false) {
    this.controller?.abort();
    const controller = new AbortController();
    this.controller = controller;
    this.handled = key;
    this.state = "loading";
    const status = h("p", { class: "rendering" }, h("span", { class: "spinner", "aria-hidden": "true" }), "rendering…");
    fill(this.body, status);
    let path = `/runs/${this.runId}/champion/video${retry ? "?retry=true" : ""}`;
    try {
      for (;;) {
        const response = await fetchRaw(path, { signal: controller.signal });
        path = `/runs/${this.runId}/champion/video`;
        if (response.status === 202) {
          const info = await response.json().catch(() => ({}));
          const wait = Number(response.headers.get("Retry-After") || info.retry_after || 2);
          await sleep(Math.min(Math.max(wait, 1), 10) * 1000, controller.signal);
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
      if (error.name !== "AbortError") this.failed(key, error.message, 0);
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
    fill(this.body, video, h("div", { class: "actions" }, download));
  }

  failed(key, message, status) {
    this.state = "failed";
    const again = h("button", { type: "button", class: "secondary", onclick: () => this.load(key, status === 502) }, "Try again");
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

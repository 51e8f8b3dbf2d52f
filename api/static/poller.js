// Polling that never overlaps itself, pauses while the tab is hidden, and stops cleanly.

export class Poller {
  /** Calls `task(signal)` every `every` ms after the previous call settled. */
  constructor(task, every, onError = () => {}) {
    this.task = task;
    this.every = every;
    this.onError = onError;
    this.timer = null;
    this.running = false;
    this.stopped = true;
    this.controller = null;
    this.resting = false;  // the task said there is nothing more to wait for
    this.onVisible = () => { if (!document.hidden && !this.running && !this.resting) this.now(); };
  }

  start() {
    this.stopped = false;
    document.addEventListener("visibilitychange", this.onVisible);
    this.now();
  }

  /** Run the task now (or right after the call in flight). */
  async now() {
    if (this.stopped) return;
    this.resting = false;
    clearTimeout(this.timer);
    if (this.running) {
      this.again = true;
      return;
    }
    this.running = true;
    this.controller = new AbortController();
    let keepGoing = true;
    try {
      keepGoing = (await this.task(this.controller.signal)) !== false;
    } catch (error) {
      if (error.name !== "AbortError") this.onError(error);
    } finally {
      this.running = false;
    }
    if (this.stopped) return;
    if (this.again) {
      this.again = false;
      this.now();
    } else if (!keepGoing) {
      this.resting = true;
    } else if (!document.hidden) {
      this.timer = setTimeout(() => this.now(), this.every);
    }
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    this.controller?.abort();
    document.removeEventListener("visibilitychange", this.onVisible);
  }
}

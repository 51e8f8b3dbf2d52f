// Numbers with their units, times and durations, status names: one place for all of them.

const NBSP = "\u00a0";

export function number(value, digits = 3) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "–";
  const abs = Math.abs(value);
  if (abs !== 0 && (abs >= 1e6 || abs < 1e-3)) return value.toExponential(2);
  return Number(value.toPrecision(digits)).toLocaleString("en-US", { maximumFractionDigits: 6 });
}

export function metres(value, digits = 3) {
  return value === null || value === undefined ? "–" : `${number(value, digits)}${NBSP}m`;
}

export function integer(value) {
  return value === null || value === undefined ? "–" : Math.round(value).toLocaleString("en-US");
}

/** Evaluations simulated per second: cache hits cost no simulation, so they are not counted. */
export function simulatedRate(value) {
  return value === null || value === undefined ? "–" : `${number(value, 3)}${NBSP}simulated/s`;
}

/** 0.4 s, 12.3 s, 4 min 05 s, 2 h 03 min. */
export function duration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "–";
  if (seconds < 60) return `${seconds < 10 ? seconds.toFixed(1) : Math.round(seconds)}${NBSP}s`;
  const s = Math.round(seconds);
  if (s < 3600) return `${Math.floor(s / 60)}${NBSP}min ${String(s % 60).padStart(2, "0")}${NBSP}s`;
  const m = Math.floor(s / 60);
  return `${Math.floor(m / 60)}${NBSP}h ${String(m % 60).padStart(2, "0")}${NBSP}min`;
}

/** A timestamp in the reader's own time zone: today as 14:03:07, else 2026-03-01 14:03. */
export function when(iso) {
  if (!iso) return "–";
  const date = new Date(iso);
  if (Number.isNaN(date.getTime())) return "–";
  const pad = (n) => String(n).padStart(2, "0");
  const time = `${pad(date.getHours())}:${pad(date.getMinutes())}:${pad(date.getSeconds())}`;
  const today = new Date();
  if (date.toDateString() === today.toDateString()) return time;
  const day = `${date.getFullYear()}-${pad(date.getMonth() + 1)}-${pad(date.getDate())}`;
  return `${day} ${time.slice(0, 5)}`;
}

/** "3 s ago", from an ISO time. */
export function ago(iso) {
  if (!iso) return "never";
  const seconds = (Date.now() - new Date(iso).getTime()) / 1000;
  if (!Number.isFinite(seconds)) return "–";
  return `${duration(Math.max(seconds, 0))} ago`;
}

export const STATUSES = ["queued", "running", "paused", "finished", "cancelled", "failed"];
export const TERMINAL = new Set(["finished", "cancelled", "failed"]);

/** A phase in periods as the nearest fraction with a denominator of at most 11 (thesis 5.2.1.1). */
export function fraction(phase) {
  if (!Number.isFinite(phase)) return "–";
  let best = [0, 1];
  let error = Infinity;
  for (let q = 1; q <= 11; q += 1) {
    const p = Math.round(phase * q);
    const e = Math.abs(phase - p / q);
    if (e < error - 1e-12) [best, error] = [[p, q], e];
  }
  if (error > 1e-4) return number(phase, 4);
  return best[0] === 0 ? "0" : `${best[0]}/${best[1]}`;
}

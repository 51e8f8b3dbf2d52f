// The champion panel: fitness and its terms, the programs as indented LISP, the per-leg
// sync table, exports, the replay, the top view (Fig. 7.7) and distance over time (Fig. 7.8).

import { api } from "./api.js";
import { SeriesChart } from "./charts.js";
import { h, fill } from "./dom.js";
import { fraction, metres, number } from "./format.js";
import { prettyLisp } from "./lisp.js";
import { topView } from "./trajectory.js";
import { VideoPanel } from "./video.js";

const SEGMENTS = ["segment 1 (at the body)", "segment 2", "segment 3 (the tip)"];
const LEG_NAMES = { FL: "front left", FR: "front right", BL: "back left", BR: "back right" };
const EXPORTS = [["lisp", "LISP"], ["python", "Python"], ["c", "C"]];
const ENDED = new Set(["cancelled", "failed", "finished"]);

function facts(pairs) {
  return h("dl", { class: "facts" }, pairs.map(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
}

export class ChampionPanel {
  constructor(runId) {
    this.runId = runId;
    this.key = null;
    this.summary = h("div", { class: "champion-summary" });
    this.programs = h("div", { class: "programs" });
    this.sync = h("div", { class: "sync" });
    this.video = new VideoPanel(runId);
    this.path = h("div", { class: "path-body" }, h("p", { class: "muted" }, "Loading the trajectory…"));
    const exports = h("div", { class: "actions exports", role: "group", "aria-label": "Download the champion" },
      EXPORTS.map(([format, label]) => h("a", {
        class: "button", href: `/runs/${runId}/champion/export?format=${format}`,
        download: "", dataset: { format },
      }, `Download ${label}`)),
      h("a", { class: "button secondary", href: `/runs/${runId}/champion/bundle`, download: "", dataset: { format: "bundle" } },
        "Download all (zip)"));
    const charts = h("div", { class: "champion-charts" });
    this.element = h("section", { class: "champion", id: "champion", "aria-labelledby": "champion-title" },
      h("h2", { id: "champion-title" }, "Champion"),
      h("p", { class: "muted", id: "champion-waiting" }, "No champion yet: it appears with the first generation."),
      h("div", { class: "champion-grid", hidden: true },
        h("section", { class: "card" }, h("h3", {}, "Fitness"), this.summary, exports),
        h("section", { class: "card" }, h("h3", {}, "Synchronisation (EA-s)"), this.sync),
        this.video.element,
        h("section", { class: "card wide" }, h("h3", {}, "Programs (EA-f), one per leg segment"), this.programs),
        h("section", { class: "card" }, h("h3", {}, "Top view of the centre block"), this.path),
        charts));
    this.distance = new SeriesChart(charts, {
      id: "chart-distance", title: "Distance from the start over time", unit: "m", yLabel: "m",
      xLabel: "time (s)", series: [{ label: "distance", color: "#0f766e" }],
    });
  }

  /** No champion to show: say why, and promise one only to a run that will still run. */
  none(status) {
    const waiting = this.element.querySelector("#champion-waiting");
    waiting.textContent = ENDED.has(status)
      ? `No champion: the run was ${status} before its first generation completed.`
      : "No champion yet: it appears with the first generation.";
  }

  /** Show `champion` (a /runs/{id}/champion body) of a run in `status` whose episodes last
   * `episodeSeconds` (its sim.duration). */
  async update(champion, status, signal, episodeSeconds = null) {
    this.video.update(champion, status, episodeSeconds);
    if (champion.updated_at === this.key) return;
    this.key = champion.updated_at;
    this.element.querySelector("#champion-waiting").hidden = true;
    this.element.querySelector(".champion-grid").hidden = false;
    this.render(champion);
    try {
      const trajectory = await api(`/runs/${this.runId}/champion/trajectory`, { signal });
      this.showPath(trajectory);
    } catch (error) {
      if (error.name === "AbortError") return;
      fill(this.path, h("p", { class: "muted" }, `No trajectory: ${error.message}`));
    }
  }

  render(c) {
    const terms = Object.entries(c.terms);
    fill(this.summary,
      h("p", { class: "big", id: "champion-fitness" }, metres(c.fitness, 4),
        h("span", { class: "muted small" }, " lower is better")),
      facts([
        ["found in", `generation ${c.generation}`],
        ["distance covered", metres(c.distance)],
        ["start to end", metres(c.distance_straight)],
        ["mean body height", metres(c.mean_height)],
        ["flipped", c.flipped === null ? "–" : c.flipped ? "yes" : "no"],
        ["episode", c.status || "–"],
      ]),
      terms.length ? h("table", { class: "terms", "aria-label": "Fitness terms" },
        h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "term"), h("th", { scope: "col", class: "num" }, "value"))),
        h("tbody", {}, terms.map(([k, v]) => h("tr", {}, h("td", {}, k), h("td", { class: "num" }, metres(v, 4)))))) : null);
    fill(this.programs,
      c.programs.map((text, i) => h("figure", { class: "program" },
        h("figcaption", {}, `Leg ${SEGMENTS[i] || `segment ${i + 1}`}`),
        h("pre", { tabindex: 0, "aria-label": `Program of ${SEGMENTS[i] || `segment ${i + 1}`}` },
          h("code", {}, prettyLisp(text))))),
      h("p", { class: "muted small" }, `function set ${c.function_set}; x is the gait phase of the leg, 0…2π`));
    fill(this.sync,
      h("table", { class: "legs", "aria-label": "Sync parameters per leg" },
        h("thead", {}, h("tr", {}, ["leg", "direction", "phase (periods)"].map((t) => h("th", { scope: "col" }, t)))),
        h("tbody", {}, c.sync.map((leg) => h("tr", { dataset: { leg: leg.leg } },
          h("td", {}, h("abbr", { title: LEG_NAMES[leg.leg] }, leg.leg), h("span", { class: "muted" }, ` ${LEG_NAMES[leg.leg]}`)),
          h("td", {}, leg.reversed ? "− reversed" : "+ forward"),
          h("td", { class: "num" }, `${fraction(leg.phase)}`, h("span", { class: "muted" }, ` = ${number(leg.phase, 4)}`)))))),
      facts([["as text", h("code", {}, c.sync_spec)], ["genome", c.representation || "–"]]));
  }

  showPath(trajectory) {
    if (!trajectory.points.length) {
      fill(this.path, h("p", { class: "muted" }, "The champion has no stored trajectory."));
      return;
    }
    fill(this.path, topView(trajectory.points, { arena: trajectory.arena, target: trajectory.target }));
    const t = trajectory.distance.map((row) => row[0]);
    const d = trajectory.distance.map((row) => row[1]);
    this.distance.setData([t, d]);
  }

  dispose() {
    this.video.dispose();
    this.distance.dispose();
  }
}

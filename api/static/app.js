// The dashboard's entry point: hash routes #/runs, #/runs/7, #/compare and #/fleet over the REST API.

import { forgetToken, savedToken } from "./api.js";
import { renderLog } from "./charts.js";
import { compareView } from "./compare.js";
import { h, fill } from "./dom.js";
import { fleetView } from "./fleet.js";
import { runView } from "./run.js";
import { runsView } from "./runs.js";

const main = document.getElementById("main");
let current = null;

function route() {
  const [path, search = ""] = (location.hash.replace(/^#/, "") || "/runs").split("?");
  const query = new URLSearchParams(search);
  current?.dispose();
  current = null;
  window.scrollTo(0, 0);
  const match = path.match(/^\/runs\/(\d+)$/);
  let section = "runs";
  if (match) {
    current = runView(main, Number(match[1]));
  } else if (path === "/compare") {
    current = compareView(main, query);
  } else if (path === "/fleet") {
    section = "fleet";
    document.title = "Fleet · gaitlab";
    current = fleetView(main);
  } else if (path === "/runs" || path === "/" || path === "") {
    document.title = "Runs · gaitlab";
    current = runsView(main, query);
  } else {
    fill(main, h("h1", {}, "Not found"), h("p", {}, "No such page. ", h("a", { href: "#/runs" }, "See the runs.")));
  }
  for (const link of document.querySelectorAll("nav [data-section]")) {
    if (link.dataset.section === section) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  main.focus({ preventScroll: true });
}

function showToken() {
  const box = document.getElementById("token-state");
  fill(box, savedToken()
    ? [h("span", { class: "muted" }, "API token saved"), " ",
      h("button", { type: "button", class: "link", onclick: forgetToken }, "forget")]
    : []);
}

// For tests and the curious: what drawing the charts cost (ms) and how many points each had.
window.gaitlab = { renderLog };

window.addEventListener("hashchange", route);
document.addEventListener("gaitlab:token", showToken);
showToken();
route();

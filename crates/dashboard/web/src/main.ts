// The dashboard's one bundle: htmx for the server-rendered pages' partial updates, the token
// control every page has, and each page's own code by `<main data-page=…>`.

import htmx from "htmx.org";
import "uplot/dist/uPlot.min.css";
import "./style.css";
import { api, authHeaders, setToken, token } from "./api";
import { comparePage } from "./compare";
import { evaluationsPage } from "./evaluations";
import { replayPage } from "./replay";
import { runPage } from "./run";
import { submitPage } from "./submit";

declare global {
  interface Window {
    htmx: typeof htmx;
  }
}
window.htmx = htmx;

// htmx requests that change something carry the token as pages' own calls do.
document.addEventListener("htmx:configRequest", (e) => {
  const detail = (e as CustomEvent).detail as { verb: string; headers: Record<string, string> };
  if (detail.verb !== "get") Object.assign(detail.headers, authHeaders());
});

function tokenControl(): void {
  const button = document.getElementById("token-button") as HTMLButtonElement | null;
  const dialog = document.getElementById("token-dialog") as HTMLDialogElement | null;
  const input = document.getElementById("token-input") as HTMLInputElement | null;
  const state = document.getElementById("token-state");
  if (!button || !dialog || !input) return;
  const control = document.getElementById("token-control");
  if (control) control.hidden = false;
  const show = () => {
    const set = token() !== null;
    if (state) state.textContent = set ? "token set" : "no token";
    button.textContent = set ? "Change token" : "Set token";
  };
  show();
  document.addEventListener("actuate:token", show);
  button.addEventListener("click", () => {
    input.value = "";
    dialog.showModal();
    input.focus();
  });
  dialog.addEventListener("close", () => {
    if (dialog.returnValue === "save" && input.value.trim()) setToken(input.value.trim());
    if (dialog.returnValue === "forget") setToken(null);
    input.value = "";
  });
}

function runsPage(): void {
  const form = document.getElementById("runs-actions") as HTMLElement | null;
  const out = document.getElementById("runs-message");
  if (!form) return;
  const selected = () =>
    [...document.querySelectorAll<HTMLInputElement>("input[name=run]:checked")].map((c) => c.value);
  form.addEventListener("click", async (e) => {
    const b = (e.target as HTMLElement).closest("button");
    if (!b) return;
    const ids = selected();
    if (b.dataset.action === "compare") {
      if (ids.length) location.href = `/compare?runs=${ids.join(",")}`;
      else if (out) out.textContent = "Select runs to compare.";
      return;
    }
    if (b.dataset.action === "cancel") {
      if (!ids.length) {
        if (out) out.textContent = "Select runs to cancel.";
        return;
      }
      const results = await Promise.allSettled(ids.map((id) => api(`/runs/${id}/cancel`, { method: "POST" })));
      const failed = results.flatMap((r, i) => (r.status === "rejected" ? [`${ids[i]}: ${(r.reason as Error).message}`] : []));
      if (out) out.textContent = failed.length ? `Not cancelled: ${failed.join("; ")}` : `Cancelled ${ids.length} run(s).`;
      refresh();
    }
    if (b.dataset.action === "cancel-group") {
      const group = b.dataset.group ?? "";
      const active = await groupRuns(group);
      const results = await Promise.allSettled(active.map((id) => api(`/runs/${id}/cancel`, { method: "POST" })));
      const failed = results.flatMap((r, i) => (r.status === "rejected" ? [`${active[i]}: ${(r.reason as Error).message}`] : []));
      if (out) out.textContent = failed.length ? `Not cancelled: ${failed.join("; ")}` : `Cancelled ${active.length} active run(s) of group ${group}.`;
      refresh();
    }
  });
}

/** The ids of the queued and running runs of `group`, every page of them. */
async function groupRuns(group: string): Promise<number[]> {
  const ids: number[] = [];
  for (const status of ["queued", "running"]) {
    let token = "";
    do {
      const q = new URLSearchParams({ group, status, page_size: "1000" });
      if (token) q.set("page_token", token);
      const page = await api<{ runs: { run_id: number }[]; next_page_token?: string }>(`/runs?${q}`);
      ids.push(...page.runs.map((r) => r.run_id));
      token = page.next_page_token ?? "";
    } while (token);
  }
  return ids;
}

/** Renders the runs table again (its statuses after an action). */
function refresh(): void {
  const table = document.getElementById("runs-table");
  if (table) void htmx.ajax("get", location.pathname + location.search, { target: table, select: "#runs-table", swap: "outerHTML" });
}

/** A table wider than a narrow window scrolls within itself: it takes the keyboard's focus
 * then, so its hidden columns can be scrolled to without a mouse. */
function scrollableTables(): void {
  for (const t of document.querySelectorAll<HTMLTableElement>("main table")) {
    if (t.scrollWidth > t.clientWidth + 1) t.tabIndex = 0;
    else t.removeAttribute("tabindex");
  }
}

tokenControl();
scrollableTables();
window.addEventListener("resize", scrollableTables);
document.addEventListener("toggle", scrollableTables, true);
document.addEventListener("htmx:afterSwap", scrollableTables);
const main = document.querySelector<HTMLElement>("main[data-page]");
switch (main?.dataset.page) {
  case "runs":
    runsPage();
    break;
  case "run":
    runPage(main);
    break;
  case "submit":
    submitPage();
    break;
  case "compare":
    comparePage(main);
    break;
  case "replay":
    replayPage();
    break;
  case "evaluations":
    evaluationsPage(main);
    break;
}
document.documentElement.dataset.js = "ready";

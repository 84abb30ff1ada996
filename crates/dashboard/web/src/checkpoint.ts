// A run page's checkpoint actions: evaluate one (the result appears, and in the table), and
// deploy one to the policy service and try an Act on an observation of its space.

import htmx from "htmx.org";
import { api } from "./api";
import { showError } from "./form";

interface Summary {
  name: string;
  mean: number;
  ci95: number;
  n: number;
}

interface Space {
  shape: number[];
  low: number[];
  high: number[];
  names: string[];
  units: string[];
}

interface Policy {
  policy_id: string;
  step: number;
  structure: string;
  spec?: { observation_kind: string; observation?: Space; action?: Space; max_items?: number };
}

function value(form: HTMLFormElement, name: string): string {
  return (form.elements.namedItem(name) as HTMLInputElement).value.trim();
}

/** A non-negative integer field, or an error naming it. */
function integer(form: HTMLFormElement, name: string): number {
  const text = value(form, name);
  if (!/^\d+$/.test(text)) throw Object.assign(new Error(`${name}: a whole number, not ${JSON.stringify(text)}`), { field: name });
  return Number(text);
}

function fieldError(form: HTMLFormElement, name: string, message: string): void {
  showError(form, null, null);
  const target = form.querySelector<HTMLElement>(`[data-error-for="${name}"]`);
  if (target) target.textContent = message;
  const control = document.getElementById(target?.dataset.control ?? "");
  control?.setAttribute("aria-invalid", "true");
  control?.focus();
}

function cell(row: HTMLTableRowElement, text: string, num = false): void {
  const td = row.insertCell();
  td.textContent = text;
  if (num) td.className = "num";
}

function evaluate(form: HTMLFormElement): void {
  const message = document.getElementById("evaluate-message");
  const result = document.getElementById("evaluate-result");
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    let episodes: number;
    let seed: number;
    try {
      episodes = integer(form, "episodes");
      seed = integer(form, "seed");
    } catch (err) {
      const field = (err as { field: string }).field;
      fieldError(form, field, (err as Error).message);
      return;
    }
    showError(form, null, message);
    const id = value(form, "checkpoint_id");
    if (message) message.textContent = `Evaluating checkpoint ${id} over ${episodes} episode(s)…`;
    if (result) result.replaceChildren();
    const button = form.querySelector<HTMLButtonElement>("button[type=submit]");
    if (button) button.disabled = true;
    try {
      const ev = await api<{ evaluation_id: number; metrics: Summary[] }>(`/checkpoints/${id}/evaluate`, {
        method: "POST",
        body: { scenario: value(form, "scenario"), episodes, seed },
      });
      if (message) message.textContent = `Evaluation ${ev.evaluation_id} recorded.`;
      const table = document.createElement("table");
      table.id = "evaluate-table";
      table.createCaption().textContent = `Evaluation ${ev.evaluation_id}: mean ± 95 % half-width`;
      const head = table.createTHead().insertRow();
      for (const h of ["Metric", "Mean", "± 95 %", "n"]) {
        const th = document.createElement("th");
        th.scope = "col";
        th.textContent = h;
        head.appendChild(th);
      }
      const body = table.createTBody();
      for (const m of ev.metrics) {
        const row = body.insertRow();
        cell(row, m.name);
        cell(row, m.mean.toPrecision(4), true);
        cell(row, m.ci95.toPrecision(3), true);
        cell(row, String(m.n), true);
      }
      result?.appendChild(table);
      const section = document.getElementById("evaluations-section");
      if (section) void htmx.ajax("get", location.pathname, { target: section, select: "#evaluations-section", swap: "outerHTML" });
    } catch (err) {
      if (message) message.textContent = "";
      showError(form, err, message);
    } finally {
      if (button) button.disabled = false;
    }
  });
}

/** The middle of each dimension's bounds (0 where a bound is infinite). */
function middle(space: Space): number[] {
  return space.low.map((lo, i) => {
    const hi = space.high[i];
    return Number.isFinite(lo) && Number.isFinite(hi) ? (lo + hi) / 2 : 0;
  });
}

function deploy(form: HTMLFormElement): void {
  const message = document.getElementById("deploy-message");
  const panel = document.getElementById("act-panel");
  const observation = document.getElementById("act-observation") as HTMLTextAreaElement;
  const actMessage = document.getElementById("act-message");
  const table = document.getElementById("act-result") as HTMLTableElement;
  let policy: Policy | null = null;
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    showError(form, null, message);
    const id = Number(value(form, "checkpoint_id"));
    if (message) message.textContent = `Loading checkpoint ${id}…`;
    try {
      policy = await api<Policy>("/policies", { method: "POST", body: { checkpoint_id: id } });
      if (message) message.textContent = `Deployed as policy ${policy.policy_id} (${policy.structure}, step ${policy.step.toLocaleString("en")}).`;
      const space = policy.spec?.observation;
      if (panel) panel.hidden = false;
      if (space) {
        observation.value = middle(space).join(", ");
        const set = policy.spec?.observation_kind === "set";
        setText("act-shape", set ? `(one item of ${space.low.length} values; more items follow on)` : `(${space.low.length} values)`);
        setText("act-names", space.names.map((n, i) => `${n} [${space.units[i] ?? ""}]`).join(", "));
      }
      observation.focus();
    } catch (err) {
      if (message) message.textContent = "";
      showError(form, err, message);
    }
  });
  document.getElementById("act-button")?.addEventListener("click", async () => {
    if (!policy) return;
    showError(form, null, actMessage);
    const parts = observation.value.split(/[\s,]+/).filter(Boolean);
    const values = parts.map(Number);
    const bad = parts.findIndex((p, i) => !Number.isFinite(values[i]) || p === "");
    if (bad >= 0 || !values.length) {
      fieldError(form, "observations", bad >= 0 ? `observations: ${JSON.stringify(parts[bad])} is not a number` : "observations: give at least one value");
      return;
    }
    const set = policy.spec?.observation_kind === "set";
    const itemDim = set ? (policy.spec?.observation?.low.length ?? 0) : 0;
    try {
      const reply = await api<{ actions: number[][] }>(`/policies/${policy.policy_id}/act`, {
        method: "POST",
        body: { observations: [{ values, item_dim: itemDim }] },
      });
      const action = policy.spec?.action;
      const body = table.tBodies[0];
      body.replaceChildren();
      reply.actions[0].forEach((a, i) => {
        const row = body.insertRow();
        cell(row, action?.names[i] ?? `a${i}`);
        cell(row, a.toPrecision(4), true);
        cell(row, action?.units[i] ?? "");
      });
      table.hidden = false;
      if (actMessage) actMessage.textContent = `${reply.actions[0].length} action value(s).`;
    } catch (err) {
      table.hidden = true;
      showError(form, err, actMessage);
    }
  });
}

function setText(id: string, text: string): void {
  const el = document.getElementById(id);
  if (el) el.textContent = text;
}

export function checkpointActions(): void {
  const ev = document.getElementById("evaluate-form") as HTMLFormElement | null;
  const dp = document.getElementById("deploy-form") as HTMLFormElement | null;
  if (ev) evaluate(ev);
  if (dp) deploy(dp);
}

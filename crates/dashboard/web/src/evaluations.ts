// /evaluations: the empty cells' buttons evaluate there, with the column's episodes and seed:
// a baseline controller (POST /baselines) or a policy's best checkpoint (POST
// /checkpoints/{id}/evaluate); the table is read again when it is recorded.

import { api, ApiError } from "./api";

export function evaluationsPage(main: HTMLElement): void {
  const task = main.dataset.task ?? "";
  const out = document.getElementById("evaluations-message");
  main.addEventListener("click", async (e) => {
    const b = (e.target as HTMLElement).closest<HTMLButtonElement>("button.evaluate");
    if (!b) return;
    const { kind, controller, checkpoint, scenario } = b.dataset;
    const episodes = Number(b.dataset.episodes);
    const seed = Number(b.dataset.seed);
    b.disabled = true;
    const what = kind === "baseline" ? controller : `checkpoint ${checkpoint}`;
    if (out) out.textContent = `Evaluating ${what} on ${episodes} episodes…`;
    try {
      if (kind === "baseline") {
        await api("/baselines", { method: "POST", body: { task, controller, scenario, episodes, seed } });
      } else {
        await api(`/checkpoints/${checkpoint}/evaluate`, { method: "POST", body: { scenario, episodes, seed } });
      }
      if (out) out.textContent = `Evaluated ${what}; reading the tables again…`;
      location.reload();
    } catch (err) {
      const field = err instanceof ApiError && err.field ? `${err.field}: ` : "";
      const hint = err instanceof ApiError && err.status === 401 ? " Set the token (top right) first." : "";
      if (out) out.textContent = `${what} was not evaluated: ${field}${(err as Error).message}.${hint}`;
      b.disabled = false;
    }
  });
}

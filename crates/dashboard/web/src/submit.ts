// /submit: check a job (the resolved config and the equivalent command) and submit it as
// one run or a group of seeds, all or nothing; errors beside the field the API names.

import { ApiError, api } from "./api";
import { showError } from "./form";

interface Validated {
  config_toml: string;
  name: string;
  task: string;
  algorithm: string;
  seed: number;
  total_steps: number;
}

/** `3`, `0-4`, `0,2,7` or a mix (`0-2,9`) as a list of distinct seeds; `[]` when empty. */
export function parseSeeds(text: string): number[] {
  const seeds: number[] = [];
  for (const part of text.split(",").map((p) => p.trim()).filter(Boolean)) {
    const range = /^(\d+)\s*-\s*(\d+)$/.exec(part);
    if (range) {
      const [lo, hi] = [Number(range[1]), Number(range[2])];
      if (hi < lo) throw new Error(`${part}: the range ends before it starts`);
      if (hi - lo >= 64) throw new Error(`${part}: at most 64 seeds`);
      for (let s = lo; s <= hi; s++) seeds.push(s);
    } else if (/^\d+$/.test(part)) {
      seeds.push(Number(part));
    } else {
      throw new Error(`${part}: not a seed or a range like 0-4`);
    }
  }
  if (seeds.some((s) => !Number.isSafeInteger(s))) throw new Error("a seed is too large");
  const seen = new Set<number>();
  for (const s of seeds) {
    if (seen.has(s)) throw new Error(`seed ${s} is given twice`);
    seen.add(s);
  }
  if (seeds.length > 64) throw new Error("at most 64 seeds");
  return seeds;
}

function field(form: HTMLFormElement, name: string): string {
  const el = form.elements.namedItem(name) as HTMLInputElement | HTMLTextAreaElement | null;
  return el ? el.value.trim() : "";
}

/** An optional number field; an error naming it when it is not one. */
function number(form: HTMLFormElement, name: string, integer: boolean): number | undefined {
  const text = field(form, name);
  if (!text) return undefined;
  const n = Number(text);
  if (!Number.isFinite(n) || (integer && !Number.isSafeInteger(n))) {
    throw new ApiError(400, "invalid_argument", `\`${text}\` is not ${integer ? "a whole number" : "a number"}`, name);
  }
  return n;
}

export function submitPage(): void {
  const form = document.getElementById("submit-form") as HTMLFormElement | null;
  if (!form) return;
  const message = document.getElementById("submit-message");
  const select = document.getElementById("f-config") as HTMLSelectElement;
  select.addEventListener("change", () => {
    if (select.value) location.href = `/submit?config=${encodeURIComponent(select.value)}`;
  });
  // Once the TOML is edited it is no longer the chosen file: say so beside the choice.
  const toml = form.querySelector<HTMLTextAreaElement>("#f-config_toml")!;
  const hint = document.getElementById("config-hint");
  toml.addEventListener("input", () => {
    if (!hint || !select.value) return;
    hint.textContent =
      toml.value === toml.defaultValue
        ? "Choosing one loads its TOML below."
        : `Edited: no longer ${select.value} as the server has it (choose it again to reload).`;
  });

  const body = () => {
    let seeds: number[];
    try {
      seeds = parseSeeds(field(form, "seeds"));
    } catch (e) {
      throw new ApiError(400, "invalid_argument", (e as Error).message, "seeds");
    }
    const run: Record<string, unknown> = {
      config_toml: form.querySelector<HTMLTextAreaElement>("#f-config_toml")!.value,
      overrides: field(form, "overrides").split("\n").map((l) => l.trim()).filter(Boolean),
      name: field(form, "name"),
      group: field(form, "group"),
    };
    const steps = number(form, "total_steps", true);
    if (steps !== undefined) run.total_steps = steps;
    const minutes = number(form, "max_minutes", false);
    if (minutes !== undefined) run.max_minutes = minutes;
    if (seeds.length === 1) run.seed = seeds[0];
    return { run, seeds };
  };

  const command = (v: Validated, seeds: number[], overrides: string[]) => {
    // The server's file only while its TOML is as loaded; an edited one is saved as a file.
    const toml = form.querySelector<HTMLTextAreaElement>("#f-config_toml")!;
    const asLoaded = select.value !== "" && toml.value === toml.defaultValue;
    const config = asLoaded ? `configs/${select.value}.toml` : "config.toml";
    const parts = ["actuate train", `--config ${config}`];
    for (const o of overrides) parts.push(`--set '${o.replace(/'/g, "'\\''")}'`);
    parts.push(`--steps ${v.total_steps}`);
    const minutes = field(form, "max_minutes");
    if (minutes) parts.push(`--max-minutes ${minutes}`);
    const line = parts.join(" \\\n    ");
    const note = asLoaded ? "" : "# config.toml: the config above, saved as a file\n";
    if (seeds.length > 1) return `${note}for seed in ${seeds.join(" ")}; do\n  ${line} \\\n    --seed $seed\ndone`;
    return `${note}${line} \\\n    --seed ${v.seed}`;
  };

  const check = async (): Promise<boolean> => {
    if (message) message.textContent = "Checking…";
    try {
      const { run, seeds } = body();
      const v = await api<Validated>("/runs/validate", { method: "POST", body: { ...run, seed: seeds[0] ?? run.seed } });
      showError(form, null, null);
      const resolved = document.getElementById("resolved")!;
      resolved.hidden = false;
      const n = Math.max(seeds.length, 1);
      document.getElementById("resolved-summary")!.textContent =
        `${n} run(s) of ${v.name}: ${v.task}, ${v.algorithm}, ${v.total_steps.toLocaleString("en")} steps each.`;
      document.getElementById("resolved-command")!.textContent = command(v, seeds, run.overrides as string[]);
      document.getElementById("resolved-config")!.textContent = v.config_toml;
      if (message) message.textContent = "The job checks out.";
      return true;
    } catch (e) {
      if (message) message.textContent = "";
      showError(form, e, message);
      return false;
    }
  };

  document.getElementById("check-button")?.addEventListener("click", () => void check());
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    const button = document.getElementById("submit-button") as HTMLButtonElement;
    button.disabled = true;
    try {
      const { run, seeds } = body();
      if (seeds.length > 1) {
        const group = await api<{ group: string }>("/run-groups", { method: "POST", body: { run, seeds } });
        location.href = `/runs?group=${encodeURIComponent(group.group)}`;
      } else {
        const created = await api<{ run_id: number }>("/runs", { method: "POST", body: run });
        location.href = `/runs/${created.run_id}`;
      }
    } catch (err) {
      // The group's fields are under `run.`; the form's are not.
      if (err instanceof ApiError && err.field?.startsWith("run.")) {
        showError(form, new ApiError(err.status, err.code, err.message, err.field.slice(4)), message);
      } else {
        showError(form, err, message);
      }
      button.disabled = false;
    }
  });
}

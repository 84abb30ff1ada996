// The replay page: one episode streamed from `GET /api/v1/episodes` as JSON lines with a
// frame per step; play, pause, step and scrub (buttons, the range, keys), the step's trace
// beside the frame and the whole trace as a table.

import { api, ApiError, authHeaders } from "./api";
import { showError } from "./form";

interface EpisodeStep {
  step: number;
  action: number[];
  reward: number;
  terminated: boolean;
  truncated: boolean;
  info: Record<string, number>;
  observation: { values: number[]; item_dim: number };
  png_base64?: string;
}

interface Space {
  names: string[];
  units: string[];
}

interface Choices {
  [task: string]: { controllers: string[]; scenarios: string[]; spec?: { action?: Space } };
}

/** The form's scenario and driver choices follow its task (the server sent them all). */
function followTask(form: HTMLFormElement): Choices {
  const choices = JSON.parse(form.dataset.choices ?? "{}") as Choices;
  const task = form.querySelector<HTMLSelectElement>("#r-task");
  const scenario = form.querySelector<HTMLSelectElement>("#r-scenario");
  const driver = form.querySelector<HTMLSelectElement>("#r-driver");
  task?.addEventListener("change", () => {
    const c = choices[task.value];
    if (!c || !scenario || !driver) return;
    scenario.replaceChildren(new Option("(default)", ""), ...c.scenarios.map((s) => new Option(s, s)));
    driver.replaceChildren(...c.controllers.map((d) => new Option(d, d)), new Option("a checkpoint…", "checkpoint"));
  });
  return choices;
}

/** A policy of `checkpoint`: one already loaded, or loaded now (which needs the token). */
async function policyFor(checkpoint: string): Promise<{ policy_id: string; spec?: { action?: Space } }> {
  const loaded = await api<{ policies: { policy_id: string; checkpoint_id: number; spec?: { action?: Space } }[] }>("/policies");
  const found = loaded.policies.find((p) => String(p.checkpoint_id) === checkpoint);
  if (found) return found;
  return api("/policies", { method: "POST", body: { checkpoint_id: Number(checkpoint) } });
}

function fmt(x: number): string {
  if (!Number.isFinite(x)) return String(x);
  const a = Math.abs(x);
  return a !== 0 && (a < 1e-3 || a >= 1e5) ? x.toExponential(3) : x.toFixed(a >= 100 ? 1 : 4).replace(/\.?0+$/, "") || "0";
}

/** Reads `reply`'s body line by line as JSON. */
async function* lines(reply: Response): AsyncGenerator<unknown> {
  const reader = reply.body!.pipeThrough(new TextDecoderStream()).getReader();
  let rest = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    rest += value;
    let nl: number;
    while ((nl = rest.indexOf("\n")) >= 0) {
      const line = rest.slice(0, nl).trim();
      rest = rest.slice(nl + 1);
      if (line) yield JSON.parse(line);
    }
  }
  if (rest.trim()) yield JSON.parse(rest);
}

export function replayPage(): void {
  const form = document.getElementById("replay-form") as HTMLFormElement | null;
  const choices = form ? followTask(form) : {};
  const player = document.getElementById("player");
  if (!form || !player) return;
  const status = document.getElementById("replay-status")!;
  const body = document.getElementById("player-body")!;
  const img = document.getElementById("r-frame") as HTMLImageElement;
  const caption = document.getElementById("r-caption")!;
  const scrub = document.getElementById("r-scrub") as HTMLInputElement;
  const speed = document.getElementById("r-speed") as HTMLSelectElement;
  const play = document.getElementById("r-play") as HTMLButtonElement;
  const now = document.getElementById("r-now")!;
  const download = document.getElementById("r-download") as HTMLAnchorElement;
  const table = document.getElementById("r-table") as HTMLTableElement;
  const task = new URLSearchParams(player.dataset.query ?? "").get("task") ?? "";
  const dt = Number(player.dataset.dt) || 0.05;

  const steps: EpisodeStep[] = [];
  const frames: string[] = [];
  const returns: number[] = [];
  let actionNames: string[] = choices[task]?.spec?.action?.names ?? [];
  let current = 0;
  let timer: number | undefined;
  let finished = false;

  const show = (i: number) => {
    if (!steps.length) return;
    current = Math.max(0, Math.min(steps.length - 1, i));
    const s = steps[current];
    img.src = frames[current] ?? "";
    img.alt = `The scene after step ${s.step}`;
    caption.textContent = `step ${s.step} of ${steps.length}${finished ? "" : " so far"}`;
    scrub.value = String(current + 1);
    scrub.setAttribute("aria-valuetext", `step ${s.step} of ${steps.length}`);
    const facts: [string, string][] = [
      ["step", String(s.step)],
      ["reward", fmt(s.reward)],
      ["return so far", fmt(returns[current])],
      ["ended", s.terminated ? "terminated" : s.truncated ? "truncated (time limit)" : "no"],
    ];
    s.action.forEach((a, k) => facts.push([`action ${actionNames[k] ?? k}`, fmt(a)]));
    for (const [k, v] of Object.entries(s.info)) facts.push([k, fmt(v)]);
    now.replaceChildren(
      ...facts.flatMap(([k, v]) => {
        const dt = document.createElement("dt");
        dt.textContent = k;
        const dd = document.createElement("dd");
        dd.textContent = v;
        return [dt, dd];
      }),
    );
    table.querySelectorAll("tr[aria-current]").forEach((r) => r.removeAttribute("aria-current"));
    table.tBodies[0]?.rows[current]?.setAttribute("aria-current", "step");
    if (timer === undefined) {
      const url = new URL(location.href);
      url.searchParams.set("step", String(s.step));
      history.replaceState(null, "", url);
    }
  };

  const pause = () => {
    if (timer !== undefined) clearInterval(timer);
    timer = undefined;
    play.textContent = "Play";
    play.setAttribute("aria-pressed", "false");
    show(current);
  };
  const start = () => {
    if (!steps.length) return;
    if (current >= steps.length - 1 && finished) show(0);
    play.textContent = "Pause";
    play.setAttribute("aria-pressed", "true");
    const tick = () => {
      if (current >= steps.length - 1) {
        if (finished) pause();
        return;
      }
      show(current + 1);
    };
    timer = window.setInterval(tick, Math.max(15, (dt * 1000) / Number(speed.value)));
  };
  const toggle = () => (timer === undefined ? start() : pause());
  const restart = () => {
    if (timer !== undefined) {
      pause();
      start();
    }
  };

  play.addEventListener("click", toggle);
  speed.addEventListener("change", restart);
  document.getElementById("r-first")!.addEventListener("click", () => (pause(), show(0)));
  document.getElementById("r-last")!.addEventListener("click", () => (pause(), show(steps.length - 1)));
  document.getElementById("r-prev")!.addEventListener("click", () => (pause(), show(current - 1)));
  document.getElementById("r-next")!.addEventListener("click", () => (pause(), show(current + 1)));
  scrub.addEventListener("input", () => {
    if (timer !== undefined) pause();
    show(Number(scrub.value) - 1);
  });
  // Keys anywhere on the page but in a text field or a list: space (or k) plays and
  // pauses, ← → step, Home End jump; the range takes its own arrows.
  document.addEventListener("keydown", (e) => {
    const t = e.target as HTMLElement;
    if (t.closest("input, select, textarea, dialog") && t !== scrub) return;
    if (e.altKey || e.ctrlKey || e.metaKey) return;
    const keys: Record<string, () => void> = {
      " ": toggle,
      k: toggle,
      ArrowLeft: () => (pause(), show(current - 1)),
      ArrowRight: () => (pause(), show(current + 1)),
      Home: () => (pause(), show(0)),
      End: () => (pause(), show(steps.length - 1)),
    };
    if (t === scrub && e.key !== " " && e.key !== "k") return;
    if (t.closest("button") && (e.key === " " || e.key === "Enter")) return;
    const act = keys[e.key];
    if (!act) return;
    e.preventDefault();
    act();
  });

  const header = () => {
    const row = table.tHead!.insertRow();
    const names = ["step", "reward", "return", "ended", ...steps[0].action.map((_, k) => `action ${actionNames[k] ?? k}`), ...Object.keys(steps[0].info)];
    for (const n of names) {
      const th = document.createElement("th");
      th.scope = "col";
      th.textContent = n;
      th.className = n === "ended" ? "" : "num";
      row.append(th);
    }
  };
  const addRow = (i: number) => {
    const s = steps[i];
    const row = table.tBodies[0].insertRow();
    const values = [String(s.step), fmt(s.reward), fmt(returns[i]), s.terminated ? "terminated" : s.truncated ? "truncated" : "", ...s.action.map(fmt), ...Object.values(s.info).map(fmt)];
    values.forEach((v, k) => {
      const td = row.insertCell();
      td.textContent = v;
      if (k !== 3) td.className = "num";
    });
  };

  const run = async () => {
    let query = player.dataset.query ?? "";
    const checkpoint = player.dataset.checkpoint;
    try {
      if (checkpoint) {
        status.textContent = `Loading checkpoint ${checkpoint} into the policy service…`;
        const policy = await policyFor(checkpoint);
        actionNames = policy.spec?.action?.names ?? actionNames;
        query += `&policy_id=${encodeURIComponent(policy.policy_id)}`;
        download.href = `/api/v1/episodes${query}`;
      }
      const reply = await fetch(`/api/v1/episodes${query}&frames=true&width=640&height=240`, {
        headers: { Accept: "application/x-ndjson", ...authHeaders() },
      });
      if (!reply.ok) {
        const e = await reply.json().catch(() => ({}));
        throw new ApiError(reply.status, e.code ?? "unknown", e.message ?? reply.statusText, e.field ?? null);
      }
      const wanted = Number(player.dataset.step) || 1;
      for await (const item of lines(reply)) {
        const line = item as EpisodeStep & { error?: { code: string; message: string; field?: string } };
        if (line.error) throw new ApiError(500, line.error.code, line.error.message, line.error.field ?? null);
        frames.push(line.png_base64 ? `data:image/png;base64,${line.png_base64}` : "");
        delete line.png_base64;
        steps.push(line);
        returns.push((returns.at(-1) ?? 0) + line.reward);
        if (steps.length === 1) header();
        addRow(steps.length - 1);
        scrub.max = String(steps.length);
        status.textContent = `Running the episode: ${steps.length} step(s) so far…`;
        if (steps.length === 1) body.hidden = false;
        if (steps.length === 1 || (timer === undefined && steps.length === wanted)) show(steps.length - 1);
      }
      finished = true;
      const last = steps.at(-1);
      status.textContent = last
        ? `${steps.length} steps, return ${fmt(returns.at(-1) ?? 0)}; the episode ${last.terminated ? "terminated" : last.truncated ? "was cut at its time limit" : "stopped at the step limit"}.`
        : "The episode has no steps.";
      player.dataset.ready = "true";
      show(Math.min(wanted, steps.length) - 1);
    } catch (e) {
      const field = e instanceof ApiError ? e.field : null;
      const target = field === "policy_id" ? new ApiError((e as ApiError).status, (e as ApiError).code, (e as ApiError).message, "checkpoint_id") : e;
      status.textContent = `The episode did not run: ${e instanceof Error ? e.message : String(e)}${e instanceof ApiError && e.status === 401 ? " (loading a checkpoint needs the token: set it at the top right)" : ""}`;
      status.classList.add("error");
      showError(form, target, null);
      player.dataset.ready = "error";
    }
  };
  void run();
}

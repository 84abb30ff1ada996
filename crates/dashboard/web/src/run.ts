// /runs/{id}: live curves over the run's SSE stream, downsampled on the server (min/max
// envelope per bucket) to the chart's width and asked again on zoom.

import { api } from "./api";
import { checkpointActions } from "./checkpoint";
import { Chart, Line, View } from "./chart";

interface Group {
  id: string;
  title: string;
  unit: string;
  keys: string[];
  labels: string[];
}

interface Series {
  key: string;
  steps: number[];
  values: number[];
  min: number[];
  max: number[];
  wall_ms: number[];
}

type Store = Map<string, { steps: number[]; values: number[]; min: number[]; max: number[]; wall: number[] }>;

const ACTIVE = new Set(["queued", "running"]);

export function viewFromUrl(): View {
  const p = new URLSearchParams(location.search);
  const smooth = Number(p.get("smooth") ?? "0.6");
  return {
    wall: p.get("x") === "wall",
    smooth: Number.isFinite(smooth) ? Math.min(Math.max(smooth, 0), 0.99) : 0.6,
    logY: p.get("log") === "1",
  };
}

/** Writes `changes` into the URL's query without a reload (the state stays shareable). */
export function setUrl(changes: Record<string, string | null>): void {
  const url = new URL(location.href);
  for (const [k, v] of Object.entries(changes)) {
    if (v === null || v === "") url.searchParams.delete(k);
    else url.searchParams.set(k, v);
  }
  history.replaceState(null, "", url);
}

/** The x/smoothing/log controls of a page with charts, bound to `view` and the URL. */
export function bindViewControls(view: View, redraw: () => void): void {
  const x = document.getElementById("x-axis") as HTMLSelectElement | null;
  const smooth = document.getElementById("smooth") as HTMLInputElement | null;
  const smoothOut = document.getElementById("smooth-value");
  const log = document.getElementById("log-y") as HTMLInputElement | null;
  if (x) {
    x.value = view.wall ? "wall" : "step";
    x.addEventListener("change", () => {
      view.wall = x.value === "wall";
      setUrl({ x: view.wall ? "wall" : null });
      redraw();
    });
  }
  if (smooth) {
    smooth.value = String(view.smooth);
    if (smoothOut) smoothOut.textContent = view.smooth.toFixed(2);
    smooth.addEventListener("input", () => {
      view.smooth = Number(smooth.value);
      if (smoothOut) smoothOut.textContent = view.smooth.toFixed(2);
      setUrl({ smooth: smooth.value });
      redraw();
    });
  }
  if (log) {
    log.checked = view.logY;
    log.addEventListener("change", () => {
      view.logY = log.checked;
      setUrl({ log: log.checked ? "1" : null });
      redraw();
    });
  }
}

export function runPage(main: HTMLElement): void {
  checkpointActions();
  const runId = main.dataset.runId!;
  const groups: Group[] = JSON.parse(document.getElementById("chart-groups")?.textContent || "[]");
  const cancel = document.getElementById("cancel-run") as HTMLButtonElement | null;
  cancel?.addEventListener("click", async () => {
    try {
      const run = await api<{ status: string }>(`/runs/${runId}/cancel`, { method: "POST" });
      setText("run-message", `Cancel asked: the run is ${run.status}.`);
    } catch (e) {
      setText("run-message", `Not cancelled: ${(e as Error).message}`);
    }
  });
  const view = viewFromUrl();
  const store: Store = new Map();
  const charts = new Map<string, Chart>();
  const keys = groups.flatMap((g) => g.keys);
  let range: [number, number] | null = null;
  let maxPoints = 1000;

  const lines = (g: Group): Line[] =>
    g.keys.flatMap((key, i) => {
      const s = store.get(key);
      if (!s || s.steps.length === 0) return [];
      return [{ label: g.labels[i], xs: view.wall ? s.wall.map((w) => w / 1000) : s.steps, ys: s.values, lo: s.min, hi: s.max }];
    });
  const redraw = () => {
    for (const g of groups) charts.get(g.id)?.set(lines(g), view);
  };

  async function load(): Promise<void> {
    const q = new URLSearchParams({ keys: keys.join(","), max_points: String(maxPoints) });
    if (range) {
      q.set("from_step", String(Math.max(0, Math.floor(range[0]))));
      q.set("to_step", String(Math.ceil(range[1])));
    }
    const status = document.getElementById("charts-status");
    try {
      const reply = await api<{ series: Series[] }>(`/runs/${runId}/metrics?${q}`);
      store.clear();
      for (const s of reply.series) {
        store.set(s.key, { steps: s.steps, values: s.values, min: s.min, max: s.max, wall: s.wall_ms });
      }
      if (status) status.textContent = reply.series.length ? "" : "No points recorded yet.";
      redraw();
      main.dataset.chartsReady = "true";
    } catch (e) {
      if (status) status.textContent = `Could not load the metrics: ${(e as Error).message}`;
    }
  }

  for (const g of groups) {
    const el = document.getElementById(`chart-${g.id}`);
    if (!el) continue;
    const chart = new Chart(
      el,
      g.unit,
      view,
      (lo, hi) => {
        // Zoom on steps only: wall time maps back through the recorded points.
        if (view.wall) return;
        range = [lo, hi];
        setUrl({ from: String(Math.floor(lo)), to: String(Math.ceil(hi)) });
        void load();
      },
      () => {
        range = null;
        setUrl({ from: null, to: null });
        void load();
      },
    );
    charts.set(g.id, chart);
    maxPoints = Math.min(2000, Math.max(200, chart.width()));
  }
  const p = new URLSearchParams(location.search);
  if (p.get("from") && p.get("to")) range = [Number(p.get("from")), Number(p.get("to"))];
  bindViewControls(view, redraw);
  void load().then(() => follow());

  function follow(): void {
    if (!ACTIVE.has(main.dataset.status ?? "")) return;
    let last = 0;
    for (const s of store.values()) last = Math.max(last, s.steps[s.steps.length - 1] ?? 0);
    const events = new EventSource(`/api/v1/runs/${runId}/events?after_step=${last}`);
    let pending = false;
    events.addEventListener("progress", (e) => {
      const p = JSON.parse((e as MessageEvent).data) as { step: number; wall_ms: number; values: Record<string, number> };
      for (const [key, value] of Object.entries(p.values)) {
        if (!keys.includes(key)) continue;
        let s = store.get(key);
        if (!s) store.set(key, (s = { steps: [], values: [], min: [], max: [], wall: [] }));
        if (s.steps.length && s.steps[s.steps.length - 1] >= p.step) continue;
        s.steps.push(p.step);
        s.values.push(value);
        s.min.push(value);
        s.max.push(value);
        s.wall.push(p.wall_ms);
      }
      setText("run-step", p.step.toLocaleString("en"));
      const bar = document.getElementById("run-progress") as HTMLProgressElement | null;
      if (bar) bar.value = p.step;
      if (!pending && !range) {
        pending = true;
        setTimeout(() => {
          pending = false;
          const longest = Math.max(...[...store.values()].map((s) => s.steps.length));
          if (longest > 2 * maxPoints) void load();
          else redraw();
        }, 500);
      }
    });
    events.addEventListener("run", (e) => {
      const run = JSON.parse((e as MessageEvent).data) as { status: string; step: number; error?: string };
      main.dataset.status = run.status;
      setText("run-status", run.status);
      const badge = document.getElementById("run-status");
      if (badge) badge.className = `status status-${run.status}`;
      if (run.error) setText("run-error", run.error);
      events.close();
      void load();
    });
    events.addEventListener("error", () => {
      if (events.readyState === EventSource.CLOSED) setText("charts-status", "The live stream closed; reload for new points.");
    });
  }
}

function setText(id: string, text: string): void {
  const el = document.getElementById(id);
  if (el) el.textContent = text;
}

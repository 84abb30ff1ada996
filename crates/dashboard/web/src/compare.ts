// /compare: groups as mean ± 95 % band (computed on the server), single runs as their
// curves, a group's seeds on a toggle; smoothing and log y as on a run's page.

import { Chart, Line } from "./chart";
import { bindViewControls, setUrl, viewFromUrl } from "./run";

interface CompareChart {
  id: string;
  unit: string;
  lines: (Line & { seed: boolean })[];
}

export function comparePage(main: HTMLElement): void {
  const charts: CompareChart[] = JSON.parse(document.getElementById("compare-data")?.textContent || "[]");
  const view = viewFromUrl();
  view.wall = false;
  const seeds = document.getElementById("c-seeds") as HTMLInputElement | null;
  const drawn = new Map<string, Chart>();
  for (const c of charts) {
    const el = document.getElementById(`chart-${c.id}`);
    if (el) drawn.set(c.id, new Chart(el, c.unit, view));
  }
  const redraw = () => {
    const withSeeds = seeds?.checked ?? false;
    for (const c of charts) drawn.get(c.id)?.set(c.lines.filter((l) => withSeeds || !l.seed), view);
  };
  seeds?.addEventListener("change", () => {
    setUrl({ seeds: seeds.checked ? "1" : null });
    redraw();
  });
  bindViewControls(view, redraw);
  redraw();
  main.dataset.chartsReady = "true";
}

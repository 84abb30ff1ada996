// Line charts on uPlot: lines told apart by dash as well as colour, min/max envelopes and
// confidence bands as fills, the raw curve faint under its smoothed one, log y, a legend
// that shows every series at the cursor, and drag-to-zoom that asks for the range again.

import uPlot from "uplot";
import { debiasedEma } from "./smooth";

/** One line: its points and, optionally, a band around it (envelope or interval). */
export interface Line {
  label: string;
  xs: number[];
  ys: (number | null)[];
  lo?: (number | null)[];
  hi?: (number | null)[];
}

export interface View {
  /** x values are Unix seconds (wall time) rather than steps. */
  wall: boolean;
  /** EMA weight β in [0, 1). */
  smooth: number;
  logY: boolean;
}

// Okabe–Ito: distinguishable with the common colour-vision deficiencies.
const COLOURS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#999999"];
const DASHES: number[][] = [[], [8, 4], [2, 3], [10, 3, 2, 3], [4, 4], [1, 6], [12, 6], [6, 2, 2, 2]];

export function colour(i: number): string {
  return COLOURS[i % COLOURS.length];
}

export function dash(i: number): number[] {
  return DASHES[Math.floor(i / 1) % DASHES.length];
}

function alpha(hex: string, a: number): string {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${a})`;
}

/** `uPlot.join` of lines with different x, each line's columns (y, lo, hi) kept together. */
function align(lines: Line[], view: View): { data: uPlot.AlignedData; cols: number[][] } {
  const tables: uPlot.AlignedData[] = [];
  const cols: number[][] = [];
  let next = 1;
  for (const l of lines) {
    const smooth = view.smooth > 0 ? debiasedEma(l.xs, l.ys, view.smooth) : null;
    const columns: (number | null)[][] = [l.ys];
    if (smooth) columns.push(smooth);
    if (l.lo && l.hi) columns.push(l.lo, l.hi);
    tables.push([l.xs, ...columns] as unknown as uPlot.AlignedData);
    cols.push(columns.map((_, k) => next + k));
    next += columns.length;
  }
  const data = tables.length ? uPlot.join(tables) : ([[]] as unknown as uPlot.AlignedData);
  return { data, cols };
}

export class Chart {
  private plot: uPlot | null = null;
  private lines: Line[] = [];
  private resize: ResizeObserver;

  constructor(
    private readonly el: HTMLElement,
    private readonly unit: string,
    private view: View,
    private readonly onZoom?: (lo: number, hi: number) => void,
    private readonly onReset?: () => void,
  ) {
    this.resize = new ResizeObserver(() => this.plot?.setSize(this.size()));
    this.resize.observe(el);
  }

  private size(): { width: number; height: number } {
    return { width: Math.max(this.el.clientWidth, 240), height: 260 };
  }

  /** Pixels across: the most points worth asking the server for. */
  width(): number {
    return this.size().width;
  }

  set(lines: Line[], view: View = this.view): void {
    this.lines = lines;
    this.view = view;
    this.draw();
  }

  private draw(): void {
    this.plot?.destroy();
    const style = getComputedStyle(document.body);
    const ink = style.getPropertyValue("--ink").trim() || "#222";
    const grid = style.getPropertyValue("--grid").trim() || "#ddd";
    const { data, cols } = align(this.lines, this.view);
    const positive = this.lines.every((l) => l.ys.every((y) => y === null || y > 0));
    const logY = this.view.logY && positive;
    this.el.dataset.logY = String(logY);
    const series: uPlot.Series[] = [{ label: this.view.wall ? "time" : "step" }];
    const bands: uPlot.Band[] = [];
    this.lines.forEach((l, i) => {
      const c = colour(i);
      const smoothed = this.view.smooth > 0;
      series.push({
        label: smoothed ? `${l.label} (raw)` : l.label,
        stroke: smoothed ? alpha(c, 0.3) : c,
        width: smoothed ? 1 : 2,
        dash: dash(i),
        spanGaps: true,
        points: { show: false },
      });
      if (smoothed) series.push({ label: l.label, stroke: c, width: 2, dash: dash(i), spanGaps: true, points: { show: false } });
      if (l.lo && l.hi) {
        const lo = series.length;
        series.push({ label: `${l.label} low`, stroke: alpha(c, 0.25), width: 0.5, spanGaps: true, points: { show: false } });
        series.push({ label: `${l.label} high`, stroke: alpha(c, 0.25), width: 0.5, spanGaps: true, points: { show: false } });
        bands.push({ series: [lo + 1, lo], fill: alpha(c, 0.15) });
      }
      void cols;
    });
    const axis = { stroke: ink, grid: { stroke: grid, width: 1 }, ticks: { stroke: grid, width: 1 } };
    const opts: uPlot.Options = {
      ...this.size(),
      series,
      bands,
      scales: { x: { time: this.view.wall }, y: logY ? { distr: 3 } : {} },
      axes: [axis, { ...axis, label: this.unit && this.unit !== "1" ? this.unit : undefined }],
      cursor: { drag: { x: true, y: false } },
      legend: { live: true },
      hooks: {
        setSelect: [
          (u) => {
            if (u.select.width < 4) return;
            const lo = u.posToVal(u.select.left, "x");
            const hi = u.posToVal(u.select.left + u.select.width, "x");
            this.onZoom?.(lo, hi);
          },
        ],
      },
    };
    this.plot = new uPlot(opts, data, this.el);
    this.plot.over.addEventListener("dblclick", () => this.onReset?.());
  }

  destroy(): void {
    this.resize.disconnect();
    this.plot?.destroy();
  }
}

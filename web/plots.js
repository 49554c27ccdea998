// Live plots like the paper's figures, over a scrolling window of service time: ‖x0 − x0d‖,
// Ψ_q per link, Ψ_R per quadrotor, thrust per quadrotor against its ceiling, and the
// estimator's uncertainty. uPlot (global `uPlot`, vendored). Pausing freezes the charts;
// samples keep arriving and show again on resume.

const PALETTE = ['#58a6ff', '#ff7b72', '#d2a8ff', '#7ee787', '#ffa657', '#79c0ff', '#f778ba', '#e3b341', '#56d4dd', '#bc8cff', '#ffab70', '#a5d6ff'];
const REDRAW_MS = 100;
const MAX_SAMPLES = 20000;

// Tick labels with enough digits for small errors (Ψ near 1e-4).
const ticks = (u, vals) => vals.map((v) => (v === 0 ? '0' : Math.abs(v) < 0.01 || Math.abs(v) >= 1e4 ? v.toExponential(0) : +v.toPrecision(3)));

function axis(label) {
  return { label, stroke: '#8a94a6', grid: { stroke: '#232a35' }, ticks: { stroke: '#2c3542' }, values: ticks, size: 56 };
}

// One chart: a title, per-series labels (a function of the series count), a y label.
class Chart {
  constructor(el, title, ylabel, labels, extra = {}) {
    this.el = el;
    this.title = title;
    this.ylabel = ylabel;
    this.labels = labels;
    this.extra = extra;
    this.plot = null;
    this.width = 0;
  }

  build(n) {
    if (this.plot) this.plot.destroy();
    const series = [{ label: 't [s]' }];
    this.labels(n).forEach((label, k) => series.push({
      label,
      stroke: (this.extra.colors && this.extra.colors(k)) || PALETTE[k % PALETTE.length],
      width: 1.4,
      dash: this.extra.dash && this.extra.dash(k),
      scale: (this.extra.scale && this.extra.scale(k)) || 'y',
      value: (u, v) => (v == null ? '—' : v.toPrecision(3)),
    }));
    const axes = [{ ...axis('t [s]'), size: 40, values: undefined }, axis(this.ylabel)];
    if (this.extra.right) axes.push({ ...axis(this.extra.right), side: 1, scale: 'r', grid: { show: false } });
    this.width = this.el.clientWidth || 420;
    this.plot = new uPlot({
      title: this.title, width: this.width, height: 170, series, axes,
      scales: { x: { time: false } },
      legend: { live: false },
      cursor: { drag: { x: true, y: false } },
    }, [[], ...series.slice(1).map(() => [])], this.el);
    this.n = n;
  }

  draw(data, n) {
    if (!this.plot || this.n !== n) this.build(n);
    const w = this.el.clientWidth;
    if (w && Math.abs(w - this.width) > 4) ((this.width = w), this.plot.setSize({ width: w, height: 170 }));
    this.plot.setData(data);
  }
}

export class Plots {
  constructor(root) {
    this.window = 30;
    this.paused = false;
    this.rows = []; // {t, x0, psiq[], psir[], thrust[], ceiling[], sx0, sq}
    const $ = (id) => root.querySelector('#' + id);
    this.x0 = new Chart($('plot-x0'), '‖x₀ − x₀d‖ (estimate)', 'm', () => ['‖x₀ − x₀d‖']);
    this.psiq = new Chart($('plot-psiq'), 'Ψ_q per link', '1 − q_dᵀq', (n) => Array.from({ length: n }, (_, i) => `link ${i + 1}`));
    this.psir = new Chart($('plot-psir'), 'Ψ_R per quadrotor', '½ tr(I − R_dᵀR)', (n) => Array.from({ length: n }, (_, j) => `quad ${j}`));
    this.thrust = new Chart($('plot-thrust'), 'thrust per quadrotor, against its ceiling', 'N',
      (n) => Array.from({ length: n }, (_, k) => (k < n / 2 ? `f${k}` : `ceiling ${k - n / 2}`)),
      { colors: (k) => PALETTE[k % (this.nq || 1)], dash: (k) => (k >= (this.nq || 1) ? [6, 4] : undefined) });
    this.sigma = new Chart($('plot-sigma'), 'estimator uncertainty', 'σ(x₀) [m]', () => ['σ(x₀) [m]', 'max σ(q_i) [rad]'],
      { right: 'σ(q) [rad]', scale: (k) => (k === 1 ? 'r' : 'y') });
    this.timer = setInterval(() => this.redraw(), REDRAW_MS);
  }

  setWindow(seconds) {
    this.window = seconds;
    this.redraw(true);
  }

  setPaused(paused) {
    this.paused = paused;
    this.redraw(true);
  }

  clear() {
    this.rows = [];
  }

  add(st) {
    if (!Number.isFinite(st.t)) return;
    const last = this.rows[this.rows.length - 1];
    if (last && st.t < last.t) this.clear(); // a replay went back in time
    if (last && st.t === last.t) return;
    const tr = st.tracking || {};
    const v = st.vehicles || [];
    const e = st.estimate || {};
    this.rows.push({
      t: st.t,
      x0: tr.x0 ?? null,
      psiq: tr.psi_q_links || [],
      psir: tr.psi_R_vehicles || [],
      thrust: v.map((q) => q.thrust),
      ceiling: v.map((q) => q.thrust_ceiling),
      sx0: Number.isFinite(e.sigma_x0) ? e.sigma_x0 : null,
      sq: Number.isFinite(e.sigma_q) ? e.sigma_q : null,
    });
    if (this.rows.length > MAX_SAMPLES) this.rows.splice(0, this.rows.length - MAX_SAMPLES);
    this.dirty = true;
  }

  redraw(force) {
    if ((this.paused && !force) || (!this.dirty && !force) || !this.rows.length) return;
    this.dirty = false;
    const end = this.rows[this.rows.length - 1].t;
    const rows = this.rows.filter((r) => r.t >= end - this.window);
    const t = rows.map((r) => r.t);
    const col = (f) => rows.map(f);
    const nl = Math.max(...rows.map((r) => r.psiq.length), 0);
    const nq = Math.max(...rows.map((r) => r.thrust.length), 0);
    this.nq = nq;
    this.x0.draw([t, col((r) => r.x0)], 1);
    this.psiq.draw([t, ...Array.from({ length: nl }, (_, i) => col((r) => r.psiq[i] ?? null))], nl);
    this.psir.draw([t, ...Array.from({ length: nq }, (_, j) => col((r) => r.psir[j] ?? null))], nq);
    this.thrust.draw([t, ...Array.from({ length: nq }, (_, j) => col((r) => r.thrust[j] ?? null)),
      ...Array.from({ length: nq }, (_, j) => col((r) => r.ceiling[j] ?? null))], 2 * nq);
    this.sigma.draw([t, col((r) => r.sx0), col((r) => r.sq)], 2);
  }
}

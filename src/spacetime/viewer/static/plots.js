// Time plots under the timeline: curves on one canvas, the time cursor on another (cheap to move).
const COLORS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f',
  '#bcbd22', '#17becf'];
const PHASE_COLORS = ['rgba(148,103,189,0.16)', 'rgba(23,190,207,0.16)', 'rgba(188,189,34,0.18)'];

export class Plot {
  // series: [{label, t: [..], y: [..] (nulls allowed), dash}], phases: [{name, t0, t1}]
  constructor(parent, title, series, phases, duration, onSeek) {
    this.el = document.createElement('div');
    this.el.className = 'plot';
    this.el.dataset.title = title;
    this.base = document.createElement('canvas');
    this.top = document.createElement('canvas');
    this.el.append(this.base, this.top);
    parent.append(this.el);
    Object.assign(this, { title, series, phases, duration, onSeek });
    this.t = 0;
    this.pad = { l: 46, r: 110, t: 16, b: 20 };
    this.range();
    const seek = (ev) => {
      const r = this.top.getBoundingClientRect();
      const x = ev.clientX - r.left;
      const t = ((x - this.pad.l) / (r.width - this.pad.l - this.pad.r)) * this.duration;
      this.onSeek(Math.min(Math.max(t, 0), this.duration));
    };
    this.top.addEventListener('pointerdown', (ev) => { this.dragging = true; seek(ev); });
    this.top.addEventListener('pointermove', (ev) => { if (this.dragging) seek(ev); });
    window.addEventListener('pointerup', () => { this.dragging = false; });
    new ResizeObserver(() => this.draw()).observe(this.el);
  }

  range() {
    const all = this.series.flatMap((s) => s.y.filter((v) => v !== null && Number.isFinite(v)));
    let lo = all.length ? Math.min(...all) : -1, hi = all.length ? Math.max(...all) : 1;
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    const m = 0.06 * (hi - lo);
    this.lo = lo - m; this.hi = hi + m;
  }

  // new curves (the same time axis): rescaled and redrawn
  setSeries(series) {
    this.series = series;
    this.range();
    this.draw();
  }

  size(c) {
    const r = this.el.getBoundingClientRect(), d = window.devicePixelRatio || 1;
    c.width = Math.max(1, Math.round(r.width * d)); c.height = Math.max(1, Math.round(r.height * d));
    const g = c.getContext('2d');
    g.setTransform(d, 0, 0, d, 0, 0);
    return [g, r.width, r.height];
  }

  x(t, w) { return this.pad.l + (t / this.duration) * (w - this.pad.l - this.pad.r); }
  y(v, h) { return this.pad.t + (1 - (v - this.lo) / (this.hi - this.lo)) * (h - this.pad.t - this.pad.b); }

  draw() {
    const [g, w, h] = this.size(this.base);
    g.clearRect(0, 0, w, h);
    g.font = '11px system-ui, sans-serif';
    const names = [...new Set(this.phases.map((p) => p.name))];
    for (const p of this.phases) {
      g.fillStyle = PHASE_COLORS[names.indexOf(p.name) % PHASE_COLORS.length];
      g.fillRect(this.x(p.t0, w), this.pad.t, this.x(p.t1, w) - this.x(p.t0, w), h - this.pad.t - this.pad.b);
    }
    g.strokeStyle = '#9aa5b1'; g.lineWidth = 1;
    g.strokeRect(this.pad.l, this.pad.t, w - this.pad.l - this.pad.r, h - this.pad.t - this.pad.b);
    g.fillStyle = '#52606d';
    g.fillText(this.title, this.pad.l, 11);
    for (const v of [this.lo, (this.lo + this.hi) / 2, this.hi]) {
      g.fillText(v.toPrecision(3), 2, this.y(v, h) + 4);
    }
    g.fillText('0', this.pad.l - 3, h - 6);
    g.fillText(`${this.duration.toFixed(2)} s`, w - this.pad.r - 34, h - 6);
    this.series.forEach((s, k) => {
      const color = COLORS[(s.color ?? k) % COLORS.length];
      g.strokeStyle = color; g.lineWidth = 1.5; g.setLineDash(s.dash ? [5, 3] : []);
      g.beginPath();
      let pen = false;
      for (let i = 0; i < s.t.length; i++) {
        const v = s.y[i];
        if (v === null || !Number.isFinite(v)) { pen = false; continue; }
        const X = this.x(s.t[i], w), Y = this.y(v, h);
        if (pen) g.lineTo(X, Y); else g.moveTo(X, Y);
        pen = true;
      }
      g.stroke();
      g.setLineDash([]);
      if (k < 12) {
        g.fillStyle = color;
        g.fillText(s.label, w - this.pad.r + 6, this.pad.t + 10 + 12 * k);
      }
    });
    this.cursor(this.t);
  }

  cursor(t) {
    this.t = t;
    const [g, w, h] = this.size(this.top);
    g.clearRect(0, 0, w, h);
    const X = this.x(Math.min(t, this.duration), w);
    g.strokeStyle = '#c0392b'; g.lineWidth = 1.5;
    g.beginPath(); g.moveTo(X, this.pad.t); g.lineTo(X, h - this.pad.b); g.stroke();
    this.el.dataset.cursorX = X.toFixed(2);   // read by the browser tests
  }
}

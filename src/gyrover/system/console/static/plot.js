// Scrolling strip charts on one canvas: a ring buffer per series, drawn every frame.
export class StripCharts {
  // rows: [{title, unit, series: [{key, color, label}]}]; window_s: visible span [s]
  constructor(canvas, rows, window_s = 10, capacity = 2048) {
    this.c = canvas; this.g = canvas.getContext("2d"); this.rows = rows; this.win = window_s;
    this.cap = capacity; this.n = 0; this.head = 0;
    this.t = new Float64Array(capacity);
    this.data = {};
    for (const r of rows) for (const s of r.series) this.data[s.key] = new Float64Array(capacity);
  }
  push(t, values) {
    if (this.n > 0 && t < this.t[(this.head - 1 + this.cap) % this.cap]) this.clear(); // reset
    this.t[this.head] = t;
    for (const k in this.data) this.data[k][this.head] = values[k];
    this.head = (this.head + 1) % this.cap; this.n = Math.min(this.n + 1, this.cap);
  }
  clear() { this.n = 0; this.head = 0; }
  draw() {
    const g = this.g, W = this.c.width, H = this.c.height, rh = H / this.rows.length;
    g.clearRect(0, 0, W, H);
    if (this.n === 0) return;
    const last = (this.head - 1 + this.cap) % this.cap, t1 = this.t[last], t0 = t1 - this.win;
    const L = 46, R = W - 6;
    this.rows.forEach((row, i) => {
      const top = i * rh + 14, bot = (i + 1) * rh - 6;
      let lo = Infinity, hi = -Infinity;
      for (let j = 0; j < this.n; j++) {
        const k = (last - j + this.cap) % this.cap;
        if (this.t[k] < t0) break;
        for (const s of row.series) { const v = this.data[s.key][k]; if (v < lo) lo = v; if (v > hi) hi = v; }
      }
      const span = row.minSpan || 1e-3;  // a flat signal is drawn flat, not magnified
      if (!(hi - lo >= span)) { const mid = isFinite(hi) ? (hi + lo) / 2 : 0; hi = mid + span / 2; lo = mid - span / 2; }
      const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
      g.strokeStyle = "#26303a"; g.strokeRect(L, top, R - L, bot - top);
      g.fillStyle = "#8a96a3"; g.font = "11px sans-serif";
      g.fillText(`${row.title} [${row.unit}]`, L + 4, top - 3);
      g.fillText(hi.toPrecision(3), 2, top + 9); g.fillText(lo.toPrecision(3), 2, bot);
      if (lo < 0 && hi > 0) {
        const y0 = bot - (0 - lo) / (hi - lo) * (bot - top);
        g.strokeStyle = "#333d48"; g.beginPath(); g.moveTo(L, y0); g.lineTo(R, y0); g.stroke();
      }
      row.series.forEach((s, si) => {
        g.strokeStyle = s.color; g.lineWidth = 1.4; g.beginPath();
        let first = true;
        for (let j = this.n - 1; j >= 0; j--) {
          const k = (last - j + this.cap) % this.cap;
          if (this.t[k] < t0) continue;
          const x = L + (this.t[k] - t0) / this.win * (R - L);
          const y = bot - (this.data[s.key][k] - lo) / (hi - lo) * (bot - top);
          if (first) { g.moveTo(x, y); first = false; } else g.lineTo(x, y);
        }
        g.stroke();
        if (s.label) { g.fillStyle = s.color; g.fillText(s.label, R - 60 + si * 28, top - 3); }
      });
    });
  }
}

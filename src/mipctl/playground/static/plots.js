// Live plots of α, v, θ̇ and the torques over the last 10 s (the estimate dashed beside the truth).
const SPAN = 10;
const PANELS = [
  { label: "α [rad]", get: (f) => [f.state[3]], est: (f) => f.estimate && f.estimate[3] },
  { label: "v [m/s]", get: (f) => [f.state[5]], est: (f) => f.estimate && f.estimate[5] },
  { label: "θ̇ [rad/s]", get: (f) => [f.state[6]], est: (f) => f.estimate && f.estimate[6] },
  { label: "τ [N m]", get: (f) => f.torques, est: () => null },
];
const COLOURS = ["#1f5fbf", "#b02a2a"];

export class Plots {
  constructor(canvas) { this.c = canvas; this.g = canvas.getContext("2d"); this.frames = []; }
  clear() { this.frames = []; }
  add(f) {
    const last = this.frames[this.frames.length - 1];
    if (last && f.t < last.t) this.frames = [];
    this.frames.push(f);
    while (this.frames.length && this.frames[0].t < f.t - SPAN) this.frames.shift();
  }
  draw() {
    const g = this.g, w = this.c.width, h = this.c.height, ph = h / PANELS.length, fr = this.frames;
    g.clearRect(0, 0, w, h);
    if (!fr.length) return;
    const t1 = fr[fr.length - 1].t, t0 = t1 - SPAN;
    PANELS.forEach((p, k) => {
      const top = k * ph + 4, hh = ph - 16;
      let lo = -1e-3, hi = 1e-3;
      for (const f of fr) {
        for (const v of p.get(f)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
        const e = p.est(f); if (e != null) { lo = Math.min(lo, e); hi = Math.max(hi, e); }
      }
      const y = (v) => top + hh - ((v - lo) / (hi - lo)) * hh, x = (t) => ((t - t0) / SPAN) * w;
      g.strokeStyle = "#ddd"; g.beginPath(); g.moveTo(0, y(0)); g.lineTo(w, y(0)); g.stroke();
      const n = p.get(fr[0]).length;
      for (let i = 0; i < n; i++) {
        g.strokeStyle = COLOURS[i]; g.beginPath();
        fr.forEach((f, j) => (j ? g.lineTo(x(f.t), y(p.get(f)[i])) : g.moveTo(x(f.t), y(p.get(f)[i]))));
        g.stroke();
      }
      if (p.est(fr[fr.length - 1]) != null) {
        g.setLineDash([4, 3]); g.strokeStyle = "#e08a00"; g.beginPath();
        let pen = false;   // (frames of another realism have no estimate: a gap)
        for (const f of fr) {
          const e = p.est(f);
          if (e == null) { pen = false; continue; }
          if (pen) g.lineTo(x(f.t), y(e)); else g.moveTo(x(f.t), y(e));
          pen = true;
        }
        g.stroke(); g.setLineDash([]);
      }
      g.fillStyle = "#333"; g.font = "11px sans-serif";
      g.fillText(`${p.label}  [${lo.toPrecision(2)}, ${hi.toPrecision(2)}]`, 4, top + 10);
    });
  }
}

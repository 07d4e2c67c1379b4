// The top view (floor grid, trail, goal, footprint with heading) and the side view (tilt).
export const ROBOT = "#1f5fbf";     // the robot's colour (the browser test looks for it)
export const ESTIMATE = "#e08a00";

export class TopView {
  constructor(canvas) {
    this.c = canvas; this.g = canvas.getContext("2d");
    this.scale = 120; this.cx = 0; this.cy = 0;  // px per m, the world point at the centre
    this.trail = []; this.drag = null;
  }
  toScreen(x, y) {
    return [this.c.width / 2 + (x - this.cx) * this.scale, this.c.height / 2 - (y - this.cy) * this.scale];
  }
  toWorld(px, py) {
    return [this.cx + (px - this.c.width / 2) / this.scale, this.cy - (py - this.c.height / 2) / this.scale];
  }
  follow(x, y) {   // keep the robot inside the middle 80 % of the view
    const hw = 0.4 * this.c.width / this.scale, hh = 0.4 * this.c.height / this.scale;
    if (Math.abs(x - this.cx) > hw) this.cx = x - Math.sign(x - this.cx) * hw;
    if (Math.abs(y - this.cy) > hh) this.cy = y - Math.sign(y - this.cy) * hh;
  }
  grid() {
    const g = this.g, w = this.c.width, h = this.c.height;
    const [x0, y1] = this.toWorld(0, 0), [x1, y0] = this.toWorld(w, h);
    g.lineWidth = 1;
    for (let gx = Math.floor(x0 * 4) / 4; gx <= x1; gx += 0.25) {
      const [px] = this.toScreen(gx, 0);
      g.strokeStyle = Math.abs(gx - Math.round(gx)) < 1e-9 ? "#c8c8c8" : "#ececec";
      g.beginPath(); g.moveTo(px, 0); g.lineTo(px, h); g.stroke();
    }
    for (let gy = Math.floor(y0 * 4) / 4; gy <= y1; gy += 0.25) {
      const [, py] = this.toScreen(0, gy);
      g.strokeStyle = Math.abs(gy - Math.round(gy)) < 1e-9 ? "#c8c8c8" : "#ececec";
      g.beginPath(); g.moveTo(0, py); g.lineTo(w, py); g.stroke();
    }
  }
  arrow(x, y, th, len, colour, width) {
    const g = this.g, [px, py] = this.toScreen(x, y);
    const ex = px + len * Math.cos(th), ey = py - len * Math.sin(th);
    g.strokeStyle = colour; g.fillStyle = colour; g.lineWidth = width;
    g.beginPath(); g.moveTo(px, py); g.lineTo(ex, ey); g.stroke();
    g.beginPath(); g.moveTo(ex, ey);
    g.lineTo(ex - 8 * Math.cos(th - 0.4), ey + 8 * Math.sin(th - 0.4));
    g.lineTo(ex - 8 * Math.cos(th + 0.4), ey + 8 * Math.sin(th + 0.4)); g.fill();
  }
  footprint(x, y, th, colour, filled) {   // the body 0.1 m × 0.2 m between its wheels, heading along +x
    const g = this.g, s = this.scale, [px, py] = this.toScreen(x, y);
    g.save(); g.translate(px, py); g.rotate(-th);
    g.fillStyle = colour; g.strokeStyle = colour; g.lineWidth = 2;
    if (filled) g.fillRect(-0.05 * s, -0.1 * s, 0.1 * s, 0.2 * s); else g.strokeRect(-0.05 * s, -0.1 * s, 0.1 * s, 0.2 * s);
    g.fillStyle = "#333";
    g.fillRect(-0.05 * s, -0.13 * s, 0.1 * s, 0.03 * s); g.fillRect(-0.05 * s, 0.1 * s, 0.1 * s, 0.03 * s);
    g.restore();
    this.arrow(x, y, th, 0.16 * s, colour, 2);
  }
  draw(f) {
    const g = this.g, s = f.state;
    this.follow(s[0], s[1]);
    g.clearRect(0, 0, this.c.width, this.c.height);
    this.grid();
    g.strokeStyle = "#8fb0e0"; g.lineWidth = 1.5; g.beginPath();
    this.trail.forEach(([x, y], i) => { const [px, py] = this.toScreen(x, y); i ? g.lineTo(px, py) : g.moveTo(px, py); });
    g.stroke();
    const goal = this.drag ? this.drag.goal : f.goal;
    const [gx, gy] = this.toScreen(goal[0], goal[1]);
    g.strokeStyle = "#2a7d3b"; g.lineWidth = 2; g.beginPath(); g.arc(gx, gy, 9, 0, 2 * Math.PI); g.stroke();
    this.arrow(goal[0], goal[1], goal[2], 28, "#2a7d3b", 2);
    this.footprint(s[0], s[1], s[2], ROBOT, true);
    if (f.estimate) this.footprint(f.estimate[0], f.estimate[1], f.estimate[2], ESTIMATE, false);  // on top
  }
  add(f) {
    const last = this.trail[this.trail.length - 1], s = f.state;
    if (!last || Math.hypot(s[0] - last[0], s[1] - last[1]) > 0.005) this.trail.push([s[0], s[1]]);
    if (this.trail.length > 4000) this.trail.shift();
  }
}

export function drawTilt(canvas, f) {   // the side view: wheel, body tilted by α, estimate dashed
  const g = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  const ox = w / 2, oy = h - 40, L = 110, R = 26;
  g.clearRect(0, 0, w, h);
  g.strokeStyle = "#999"; g.beginPath(); g.moveTo(0, oy + R); g.lineTo(w, oy + R); g.stroke();
  const body = (a, colour, dash, width) => {
    g.setLineDash(dash); g.strokeStyle = colour; g.lineWidth = width; g.lineCap = "round";
    g.beginPath(); g.moveTo(ox, oy); g.lineTo(ox + L * Math.sin(a), oy - L * Math.cos(a)); g.stroke();
    g.setLineDash([]); g.lineWidth = 1;
  };
  body(f.state[3], ROBOT, [], 10);
  if (f.estimate) body(f.estimate[3], ESTIMATE, [6, 6], 4);   // the estimate over the truth
  g.fillStyle = "#333"; g.beginPath(); g.arc(ox, oy, R, 0, 2 * Math.PI); g.fill();
  g.fillStyle = "#222"; g.font = "12px sans-serif";
  g.fillText(`α = ${(f.state[3] * 180 / Math.PI).toFixed(2)}°`, 8, 16);
}

// Top-down map: path, heading, goal, line, waypoints, camera fixes; world <-> screen.
export class MapView {
  constructor(canvas) {
    this.c = canvas; this.g = canvas.getContext("2d");
    this.path = []; this.maxPath = 6000; this.fixes = []; this.picks = [];
    this.view = { cx: 0, cy: 0, scale: 60 };  // pixels per metre
    this.minSpan = 6;  // metres always visible
  }
  addPose(x, y) {
    const p = this.path[this.path.length - 1];
    if (!p || Math.hypot(p[0] - x, p[1] - y) > 0.01) this.path.push([x, y]);
    if (this.path.length > this.maxPath) this.path.splice(0, this.path.length - this.maxPath);
  }
  addFix(x, y) { this.fixes.push([x, y]); if (this.fixes.length > 200) this.fixes.shift(); }
  clear() { this.path = []; this.fixes = []; }
  // fit the view to the robot, the path's recent part and the targets
  fit(pts) {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const [x, y] of pts) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
    if (!isFinite(x0)) { x0 = y0 = -1; x1 = y1 = 1; }
    const span = Math.max(this.minSpan, 1.25 * Math.max(x1 - x0, y1 - y0));
    const v = this.view, W = this.c.width, H = this.c.height;
    const want = Math.min(W, H) / span, cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    // move the view only when needed, so that clicks land where the user aimed
    if (Math.abs(want - v.scale) / v.scale > 0.25 || Math.abs(cx - v.cx) * v.scale > W / 4 || Math.abs(cy - v.cy) * v.scale > H / 4) {
      v.scale = want; v.cx = cx; v.cy = cy;
    }
  }
  toScreen(x, y) { const v = this.view; return [this.c.width / 2 + (x - v.cx) * v.scale, this.c.height / 2 - (y - v.cy) * v.scale]; }
  toWorld(px, py) { const v = this.view; return [v.cx + (px - this.c.width / 2) / v.scale, v.cy - (py - this.c.height / 2) / v.scale]; }
  draw(m) {
    const g = this.g, W = this.c.width, H = this.c.height;
    const pts = [[m.x, m.y], ...this.path.slice(-1500), ...this.picks];
    if (m.goal) pts.push(m.goal);
    if (m.line) pts.push([m.line[0], m.line[1]], [m.line[2], m.line[3]]);
    if (m.waypoints) pts.push(...m.waypoints);
    if (this.frozen) { /* keep the view while picking */ } else this.fit(pts);
    g.clearRect(0, 0, W, H);
    // grid, 1 m
    const [wx0, wy1] = this.toWorld(0, 0), [wx1, wy0] = this.toWorld(W, H);
    g.strokeStyle = "#1c242c"; g.lineWidth = 1; g.beginPath();
    for (let x = Math.ceil(wx0); x <= wx1; x++) { const [px] = this.toScreen(x, 0); g.moveTo(px, 0); g.lineTo(px, H); }
    for (let y = Math.ceil(wy0); y <= wy1; y++) { const [, py] = this.toScreen(0, y); g.moveTo(0, py); g.lineTo(W, py); }
    g.stroke();
    const [ox, oy] = this.toScreen(0, 0);
    g.strokeStyle = "#3a4653"; g.beginPath(); g.moveTo(ox - 8, oy); g.lineTo(ox + 8, oy); g.moveTo(ox, oy - 8); g.lineTo(ox, oy + 8); g.stroke();
    g.fillStyle = "#8a96a3"; g.font = "11px sans-serif"; g.fillText("1 m grid", 6, H - 6);
    // targets
    if (m.line) this.polyline([[m.line[0], m.line[1]], [m.line[2], m.line[3]]], "#ffd166", 2);
    if (m.waypoints) { this.polyline(m.waypoints, "#ffd166", 2); m.waypoints.forEach(p => this.dot(p, 4, "#ffd166")); }
    if (m.goal) this.cross(m.goal, "#ff6b6b");
    if (m.carrot) this.dot(m.carrot, 3, "#c77dff");
    if (this.picks.length) { this.polyline(this.picks, "#ffffff", 1); this.picks.forEach(p => this.dot(p, 4, "#ffffff")); }
    // path and camera fixes
    this.polyline(this.path, "#4fb3ff", 1.5);
    this.fixes.forEach(p => this.dot(p, 2, "#06d6a0"));
    // robot: contact point and heading arrow (A.x = (cos alpha, sin alpha))
    const [rx, ry] = this.toScreen(m.x, m.y), a = m.alpha;
    g.fillStyle = "#ffffff"; g.beginPath(); g.arc(rx, ry, 5, 0, 2 * Math.PI); g.fill();
    g.strokeStyle = "#ffffff"; g.lineWidth = 2; g.beginPath(); g.moveTo(rx, ry);
    g.lineTo(rx + 24 * Math.cos(a), ry - 24 * Math.sin(a)); g.stroke();
  }
  polyline(p, color, w) {
    if (p.length < 2) return;
    const g = this.g; g.strokeStyle = color; g.lineWidth = w; g.beginPath();
    p.forEach(([x, y], i) => { const [px, py] = this.toScreen(x, y); if (i) g.lineTo(px, py); else g.moveTo(px, py); });
    g.stroke();
  }
  dot([x, y], r, color) { const [px, py] = this.toScreen(x, y); const g = this.g; g.fillStyle = color; g.beginPath(); g.arc(px, py, r, 0, 2 * Math.PI); g.fill(); }
  cross([x, y], color) {
    const [px, py] = this.toScreen(x, y), g = this.g; g.strokeStyle = color; g.lineWidth = 2; g.beginPath();
    g.moveTo(px - 7, py - 7); g.lineTo(px + 7, py + 7); g.moveTo(px - 7, py + 7); g.lineTo(px + 7, py - 7); g.stroke();
  }
}

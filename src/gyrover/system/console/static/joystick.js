// An on-screen joystick (Pointer Events: mouse, pen and touch alike); value in [-1, 1]^2.
export class Joystick {
  constructor(el, onChange) {
    this.el = el; this.knob = el.querySelector(".knob"); this.onChange = onChange;
    this.x = 0; this.y = 0; this.pointer = null;
    el.addEventListener("pointerdown", e => { this.pointer = e.pointerId; el.setPointerCapture(e.pointerId); el.classList.add("held"); this.move(e); e.preventDefault(); });
    el.addEventListener("pointermove", e => { if (e.pointerId === this.pointer) this.move(e); });
    const up = e => { if (e.pointerId === this.pointer) this.release(); };
    el.addEventListener("pointerup", up); el.addEventListener("pointercancel", up);
    el.addEventListener("lostpointercapture", up);
  }
  get held() { return this.pointer !== null; }
  move(e) {
    const r = this.el.getBoundingClientRect(), R = r.width / 2 - 20;
    let dx = (e.clientX - r.left - r.width / 2) / R, dy = -(e.clientY - r.top - r.height / 2) / R;
    const n = Math.hypot(dx, dy); if (n > 1) { dx /= n; dy /= n; }
    this.set(dx, dy);
  }
  set(x, y) {
    this.x = Math.abs(x) < 0.05 ? 0 : x; this.y = Math.abs(y) < 0.05 ? 0 : y;
    const R = this.el.clientWidth / 2 - 20;
    this.knob.style.transform = `translate(${this.x * R}px, ${-this.y * R}px)`;
    this.onChange();
  }
  release() { this.pointer = null; this.el.classList.remove("held"); this.set(0, 0); }
}

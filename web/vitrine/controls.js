// vitrine/controls.js: mouse, touch and keys on the viewer's canvas, as the viewer's own
// calls. Left drag rotates about the view axes (DRAG_DEGREES a pixel), right or shift drag
// pans, the wheel zooms toward the cursor, double-click frames. Touch: one finger rotates, two
// pinch and pan. Keys (canvas focused): arrows rotate 5 degrees, + and - zoom, R resets.

const DRAG_DEGREES = 0.5;

// Two pointers' midpoint in canvas CSS pixels, and their distance.
export function pinchState(canvas, pointers) {
  const [a, b] = [...pointers.values()];
  const r = canvas.getBoundingClientRect();
  return { x: (a[0] + b[0]) / 2 - r.left, y: (a[1] + b[1]) / 2 - r.top,
           d: Math.hypot(a[0] - b[0], a[1] - b[1]) || 1 };
}

export function attachControls(v) {
  const c = v.canvas;
  if (!c.hasAttribute('tabindex')) c.tabIndex = 0;
  const pointers = new Map();
  let mode = null, pinch = null;
  c.addEventListener('contextmenu', (e) => e.preventDefault());
  c.addEventListener('pointerdown', (e) => {
    c.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, [e.clientX, e.clientY]);
    mode = e.button === 2 || e.shiftKey ? 'pan' : 'rotate';
    if (pointers.size === 2) pinch = v.pinchState(pointers);
  });
  c.addEventListener('pointermove', (e) => {
    const prev = pointers.get(e.pointerId);
    if (!prev) return;
    const dx = e.clientX - prev[0], dy = e.clientY - prev[1];
    pointers.set(e.pointerId, [e.clientX, e.clientY]);
    if (pointers.size === 2) {
      const now = v.pinchState(pointers);
      if (pinch) {
        v.zoomAt(now.x, now.y, now.d / pinch.d);
        v.pan(now.x - pinch.x, now.y - pinch.y);
      }
      pinch = now;
    } else if (mode === 'pan') {
      v.pan(dx, dy);
    } else {
      v.rotate(dy * DRAG_DEGREES, dx * DRAG_DEGREES, 0, { relative: true });
    }
  });
  const up = (e) => {
    pointers.delete(e.pointerId);
    if (pointers.size < 2) pinch = null;
  };
  c.addEventListener('pointerup', up);
  c.addEventListener('pointercancel', up);
  c.addEventListener('wheel', (e) => {
    e.preventDefault();
    const r = c.getBoundingClientRect();
    v.zoomAt(e.clientX - r.left, e.clientY - r.top, Math.pow(1.0015, -e.deltaY));
  }, { passive: false });
  c.addEventListener('dblclick', () => v.frame());
  c.addEventListener('keydown', (e) => {
    const k = e.key;
    if (k === 'ArrowLeft') v.rotate(0, -5, 0, { relative: true });
    else if (k === 'ArrowRight') v.rotate(0, 5, 0, { relative: true });
    else if (k === 'ArrowUp') v.rotate(-5, 0, 0, { relative: true });
    else if (k === 'ArrowDown') v.rotate(5, 0, 0, { relative: true });
    else if (k === '+' || k === '=') v.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 1.2);
    else if (k === '-') v.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 1 / 1.2);
    else if (k === 'r' || k === 'R') v.reset();
    else return;
    e.preventDefault();
  });
}

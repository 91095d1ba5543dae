// The 3D view (the thesis's Figure 21): the field as a surface, the robots' trajectories
// drawn on it. three.js, loaded only when the panel is first opened; without WebGL the
// panel says so and the rest of the page goes on.
export class View3d {
  constructor(box, panel, source, colormap) {
    this.box = box; this.panel = panel; this.source = source; this.colormap = colormap;
    this.three = null; this.loading = false; this.failed = null;
    this.fieldDirty = true; this.pathsDirty = true; this.viewDirty = true;
    panel.addEventListener("toggle", () => { if (panel.open) this.start(); });
  }
  setField() { this.fieldDirty = true; this.pathsDirty = true; }
  setOverlay() { this.fieldDirty = true; }
  markPaths() { this.pathsDirty = true; }

  async start() {
    if (this.three || this.loading || this.failed) return;
    this.loading = true;
    try {
      const THREE = await import("/vendor/three.module.js");
      const { OrbitControls } = await import("/vendor/OrbitControls.js");
      const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      renderer.setPixelRatio(window.devicePixelRatio || 1);
      renderer.setSize(this.box.clientWidth, this.box.clientHeight);
      this.box.appendChild(renderer.domElement);
      const scene = new THREE.Scene();
      scene.background = new THREE.Color(0xf4f5f7);
      const camera = new THREE.PerspectiveCamera(45, this.box.clientWidth / this.box.clientHeight, 0.01, 100);
      camera.up.set(0, 0, 1);
      camera.position.set(1.3, -1.6, 1.3);
      const controls = new OrbitControls(camera, renderer.domElement);
      controls.addEventListener("change", () => { this.viewDirty = true; });
      scene.add(new THREE.AmbientLight(0xffffff, 1.0));
      this.three = { THREE, renderer, scene, camera, controls, surface: null, lines: null };
      this.fieldDirty = true; this.pathsDirty = true;
    } catch (e) {
      this.failed = String(e);
      this.box.textContent = `The 3D view needs WebGL, which this browser did not give: ${e.message || e}`;
    }
    this.loading = false;
  }

  // Metres to the unit box the view draws in: the longer side of the domain is 2.
  frame(field) {
    const w = field.x1 - field.x0, h = field.y1 - field.y0, s = 2 / Math.max(w, h);
    return {
      x: (x) => (x - (field.x0 + field.x1) / 2) * s,
      y: (y) => (y - (field.y0 + field.y1) / 2) * s,
      z: (v) => (field.hi > field.lo ? (v - field.lo) / (field.hi - field.lo) : 0) * 0.6,
    };
  }

  valueAt(field, x, y) {
    const fx = ((x - field.x0) / (field.x1 - field.x0)) * (field.nx - 1);
    const fy = ((y - field.y0) / (field.y1 - field.y0)) * (field.ny - 1);
    const i = Math.min(field.nx - 2, Math.max(0, Math.floor(fx))), j = Math.min(field.ny - 2, Math.max(0, Math.floor(fy)));
    const u = Math.min(1, Math.max(0, fx - i)), v = Math.min(1, Math.max(0, fy - j));
    const at = (a, b) => field.values[b * field.nx + a];
    return (1 - u) * (1 - v) * at(i, j) + u * (1 - v) * at(i + 1, j) + (1 - u) * v * at(i, j + 1) + u * v * at(i + 1, j + 1);
  }

  render() {
    const t = this.three;
    if (!t || !this.panel.open) return;
    const { field, paths } = this.source();
    if (!field) return;
    const { THREE } = t;
    const f = this.frame(field);
    if (this.fieldDirty) {
      if (t.surface) { t.scene.remove(t.surface); t.surface.geometry.dispose(); }
      const g = new THREE.BufferGeometry();
      const pos = new Float32Array(field.nx * field.ny * 3), col = new Float32Array(field.nx * field.ny * 3);
      for (let j = 0; j < field.ny; j++) for (let i = 0; i < field.nx; i++) {
        const k = j * field.nx + i, v = field.values[k];
        pos[3 * k] = f.x(field.x0 + ((field.x1 - field.x0) * i) / (field.nx - 1));
        pos[3 * k + 1] = f.y(field.y0 + ((field.y1 - field.y0) * j) / (field.ny - 1));
        pos[3 * k + 2] = f.z(v);
        const c = this.colormap(field.hi > field.lo ? (v - field.lo) / (field.hi - field.lo) : 0);
        col[3 * k] = c[0] / 255; col[3 * k + 1] = c[1] / 255; col[3 * k + 2] = c[2] / 255;
      }
      const index = [];
      for (let j = 0; j + 1 < field.ny; j++) for (let i = 0; i + 1 < field.nx; i++) {
        const a = j * field.nx + i, b = a + 1, c = a + field.nx, d = c + 1;
        index.push(a, b, d, a, d, c);
      }
      g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
      g.setAttribute("color", new THREE.BufferAttribute(col, 3));
      g.setIndex(index);
      t.surface = new THREE.Mesh(g, new THREE.MeshBasicMaterial({ vertexColors: true, side: THREE.DoubleSide, transparent: true, opacity: 0.9 }));
      t.scene.add(t.surface);
      this.fieldDirty = false; this.viewDirty = true;
    }
    // Trajectories are rebuilt at most twice a second (a long run's are 800k vertices).
    const now = performance.now();
    if (this.pathsDirty && paths.xs.length > 1 && !(now - (this.pathsBuilt || 0) < 500)) {
      this.pathsBuilt = now;
      if (t.lines) { t.scene.remove(t.lines); t.lines.geometry.dispose(); }
      const pts = [];
      const colors = [];
      const palette = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194], [23, 190, 207], [188, 189, 34], [30, 30, 30]];
      for (let r = 0; r < paths.robots; r++) {
        const c = palette[r % palette.length];
        for (let s = 1; s < paths.xs.length; s++) {
          for (const q of [s - 1, s]) {
            const x = paths.xs[q][r], y = paths.ys[q][r];
            pts.push(f.x(x), f.y(y), f.z(this.valueAt(field, x, y)) + 0.01);
            colors.push(c[0] / 255, c[1] / 255, c[2] / 255);
          }
        }
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.Float32BufferAttribute(pts, 3));
      g.setAttribute("color", new THREE.Float32BufferAttribute(colors, 3));
      t.lines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true }));
      t.scene.add(t.lines);
      this.pathsDirty = false; this.viewDirty = true;
    }
    const w = this.box.clientWidth, h = this.box.clientHeight;
    if (t.renderer.domElement.width !== Math.round(w * (window.devicePixelRatio || 1))) {
      t.renderer.setSize(w, h); t.camera.aspect = w / h; t.camera.updateProjectionMatrix(); this.viewDirty = true;
    }
    if (this.viewDirty) { t.renderer.render(t.scene, t.camera); this.viewDirty = false; }
  }
}

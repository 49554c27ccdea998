// The 3-D view: the hose as its links and point masses, each quadrotor with its attitude and
// thrust vector, the desired shape ghosted, the ground and the geofence. Model frame: x east,
// y north, z up (the service converts MAVLink's NED at its edge); metres.
import * as THREE from '/web/vendor/three.min.js';

const HOSE = 0xf0883e, GHOST = 0x8b949e, THRUST = 0x3fb950, FENCE = 0xa371f7;
const QUAD_COLORS = [0x58a6ff, 0xff7b72, 0xd2a8ff, 0x7ee787, 0xffa657, 0x79c0ff];

// Line segments along the 12 edges of the box [min, max].
function boxEdges(min, max, color) {
  const [a, b] = [min, max];
  const c = [[a[0], a[1]], [b[0], a[1]], [b[0], b[1]], [a[0], b[1]]];
  const pts = [];
  for (let k = 0; k < 4; k++) {
    const [p, q] = [c[k], c[(k + 1) % 4]];
    pts.push(p[0], p[1], a[2], q[0], q[1], a[2], p[0], p[1], b[2], q[0], q[1], b[2], p[0], p[1], a[2], p[0], p[1], b[2]);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pts, 3));
  return new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color, transparent: true, opacity: 0.55 }));
}

// A quadrotor: an X of arms and four rotors in its body frame (FLU), arm length `arm`.
function quadModel(color, arm = 0.17) {
  const g = new THREE.Group();
  const mat = new THREE.MeshLambertMaterial({ color });
  for (const angle of [Math.PI / 4, -Math.PI / 4]) {
    const bar = new THREE.Mesh(new THREE.BoxGeometry(2 * arm, 0.02, 0.015), mat);
    bar.rotation.z = angle;
    g.add(bar);
  }
  const rotor = new THREE.MeshLambertMaterial({ color: 0xc9d1d9, transparent: true, opacity: 0.6 });
  for (let k = 0; k < 4; k++) {
    const a = Math.PI / 4 + (k * Math.PI) / 2;
    const r = new THREE.Mesh(new THREE.CylinderGeometry(0.07, 0.07, 0.008, 20), rotor);
    r.rotation.x = Math.PI / 2; // cylinder axis (y) onto body z
    r.position.set(arm * Math.cos(a), arm * Math.sin(a), 0.02);
    g.add(r);
  }
  const nose = new THREE.Mesh(new THREE.SphereGeometry(0.025, 10, 8), new THREE.MeshLambertMaterial({ color: 0xffffff }));
  nose.position.set(0.06, 0, 0.01);
  g.add(nose);
  return g;
}

function polyline(color, dashed) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(new Float32Array(3 * 64), 3));
  const m = dashed
    ? new THREE.LineDashedMaterial({ color, dashSize: 0.06, gapSize: 0.04, transparent: true, opacity: 0.8 })
    : new THREE.LineBasicMaterial({ color, linewidth: 2 });
  return new THREE.Line(g, m);
}

function setPoints(line, points) {
  const attr = line.geometry.getAttribute('position');
  if (attr.count < points.length) {
    line.geometry.setAttribute('position', new THREE.Float32BufferAttribute(new Float32Array(3 * points.length), 3));
  }
  const a = line.geometry.getAttribute('position');
  points.forEach((p, k) => a.setXYZ(k, p[0], p[1], p[2]));
  a.needsUpdate = true;
  line.geometry.setDrawRange(0, points.length);
  line.geometry.computeBoundingSphere();
  if (line.material.isLineDashedMaterial) line.computeLineDistances();
}

export class View3D {
  constructor(canvas, OrbitControls) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x0b0e13);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.05, 500);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(3.5, -5.5, 4.5);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.enableDamping = true;
    this.controls.target.set(0.3, 0, 1);
    this.controls.addEventListener('change', () => (this.dirty = true));
    this.scene.add(new THREE.AmbientLight(0xffffff, 0.8));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(3, -4, 8);
    this.scene.add(sun);
    this.ground = new THREE.GridHelper(20, 40, 0x3d4654, 0x232a35);
    this.ground.rotation.x = Math.PI / 2; // the grid's plane (xz) onto xy
    this.scene.add(this.ground);
    this.fence = null;
    this.hose = polyline(HOSE, false);
    this.ghost = polyline(GHOST, true);
    this.scene.add(this.hose, this.ghost);
    this.masses = [];
    this.quads = [];
    this.ghostQuads = [];
    this.follow = true;
    this.dirty = true;
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    this.resize();
    const loop = () => {
      this.controls.update();
      if (this.dirty) {
        this.renderer.render(this.scene, this.camera);
        this.dirty = false;
        this.frames = (this.frames || 0) + 1;
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  resize() {
    const r = this.canvas.parentElement.getBoundingClientRect();
    const [w, h] = [Math.max(200, r.width), Math.max(200, r.height)];
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  // The safety envelope from the running config (`safety.geofence_min/max`, `ground`).
  setSite(safety) {
    if (!safety) return;
    if (this.fence) this.scene.remove(this.fence);
    const [min, max] = [safety.geofence_min, safety.geofence_max];
    if (min && max && min.every(Number.isFinite) && max.every(Number.isFinite) && max[0] - min[0] < 1000) {
      this.fence = boxEdges(min, max, FENCE);
      this.scene.add(this.fence);
    }
    if (Number.isFinite(safety.ground) && Math.abs(safety.ground) < 1000) this.ground.position.z = safety.ground;
    this.dirty = true;
  }

  ensureQuads(n) {
    while (this.quads.length < n) {
      const k = this.quads.length;
      const body = quadModel(QUAD_COLORS[k % QUAD_COLORS.length]);
      const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 0.5, THRUST, 0.08, 0.05);
      this.scene.add(body, arrow);
      this.quads.push({ body, arrow });
      const ghost = quadModel(GHOST);
      ghost.traverse((o) => o.material && ((o.material = o.material.clone()), (o.material.transparent = true), (o.material.opacity = 0.25)));
      this.scene.add(ghost);
      this.ghostQuads.push(ghost);
    }
  }

  ensureMasses(n) {
    while (this.masses.length < n) {
      const m = new THREE.Mesh(new THREE.SphereGeometry(0.022, 10, 8), new THREE.MeshLambertMaterial({ color: HOSE }));
      this.scene.add(m);
      this.masses.push(m);
    }
    this.masses.forEach((m, k) => (m.visible = k < n));
  }

  // Draws one status document.
  update(st) {
    const points = st.estimate && st.estimate.points;
    if (points && points.length) {
      setPoints(this.hose, points);
      this.ensureMasses(points.length);
      points.forEach((p, k) => this.masses[k].position.set(p[0], p[1], p[2]));
    }
    const vehicles = st.vehicles || [];
    this.ensureQuads(vehicles.length);
    const up = new THREE.Vector3(0, 0, 1);
    vehicles.forEach((v, j) => {
      const { body, arrow } = this.quads[j];
      const [w, x, y, z] = v.attitude;
      const q = new THREE.Quaternion(x, y, z, w);
      body.position.set(...v.position);
      body.quaternion.copy(q);
      // Thrust along body z; 0.6 m at full throttle.
      const f = v.max_thrust > 0 ? v.thrust / v.max_thrust : 0;
      arrow.position.set(...v.position);
      arrow.setDirection(up.clone().applyQuaternion(q));
      arrow.setLength(Math.max(0.02, 0.6 * f), 0.08, 0.05);
      arrow.visible = f > 0.005;
    });
    const desired = st.desired;
    this.ghost.visible = !!desired;
    if (desired) {
      setPoints(this.ghost, desired);
      // The desired formation's quadrotors, at the hose points they are attached to.
      vehicles.forEach((v, j) => {
        const p = desired[v.index];
        this.ghostQuads[j].visible = !!p;
        if (p) this.ghostQuads[j].position.set(...p);
      });
    } else {
      this.ghostQuads.forEach((g) => (g.visible = false));
    }
    if (points && points.length && !this.framed) {
      // The first view frames the team from its south-east, 4 m away.
      const c = points.reduce((a, p) => [a[0] + p[0], a[1] + p[1], a[2] + p[2]], [0, 0, 0]).map((s) => s / points.length);
      this.controls.target.set(...c);
      this.camera.position.set(c[0] + 2.2, c[1] - 3.0, c[2] + 1.6);
      this.framed = true;
    }
    if (this.follow && points && points.length) {
      const c = points.reduce((a, p) => [a[0] + p[0], a[1] + p[1], a[2] + p[2]], [0, 0, 0]).map((s) => s / points.length);
      const t = this.controls.target;
      const d = new THREE.Vector3(c[0] - t.x, c[1] - t.y, c[2] - t.z).multiplyScalar(0.1);
      t.add(d);
      this.camera.position.add(d);
    }
    this.dirty = true;
  }
}

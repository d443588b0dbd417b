// The swarm scene: vehicles with heading and trail, centroid track, ground, ceiling, geofence,
// walls with their gap, and the two controller planes with their normals.
import * as THREE from "three";
import { dirToThree, nedToThree } from "./frames.js";

const TRAIL_POINTS = 40; // about 1.3 s at 30 frames/s
const TRACK_POINTS = 900; // the centroid's last 30 s
const PUSH_M_PER_UNIT = 20;
const COLOURS = { member: 0xffa13d, idle: 0x9fb3c8, lost: 0xe0443a, left: 0x4aa3ff, right: 0x5fdc7a };

function lineBuffer(n, colour, opacity = 1) {
  const geom = new THREE.BufferGeometry();
  geom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(n * 3), 3));
  geom.setDrawRange(0, 0);
  const mat = new THREE.LineBasicMaterial({ color: colour, transparent: opacity < 1, opacity });
  const line = new THREE.Line(geom, mat);
  line.frustumCulled = false;
  return { line, n, count: 0 };
}

function pushPoint(buf, v) {
  const a = buf.line.geometry.attributes.position;
  if (buf.count < buf.n) {
    a.setXYZ(buf.count, v.x, v.y, v.z);
    buf.count += 1;
  } else {
    a.array.copyWithin(0, 3);
    a.setXYZ(buf.n - 1, v.x, v.y, v.z);
  }
  a.needsUpdate = true;
  buf.line.geometry.setDrawRange(0, buf.count);
}

export class SwarmScene {
  constructor() {
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x101418);
    this.root = new THREE.Group(); // world NED content; its matrix changes in XR
    this.root.name = "world";
    this.scene.add(this.root);
    this.scene.add(new THREE.HemisphereLight(0xdde8ff, 0x30281c, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(40, 120, 60);
    this.scene.add(sun);
    this.envGroup = new THREE.Group();
    this.envGroup.name = "environment";
    this.vehicleGroup = new THREE.Group();
    this.vehicleGroup.name = "vehicles";
    this.trailGroup = new THREE.Group();
    this.root.add(this.envGroup, this.vehicleGroup, this.trailGroup);
    this.vehicles = new Map(); // sysid -> {mesh, trail, target, vel}
    this.track = lineBuffer(TRACK_POINTS, 0xffe28a, 0.8);
    this.track.line.name = "centroid-track";
    this.root.add(this.track.line);
    this.centroidMark = new THREE.Mesh(new THREE.SphereGeometry(0.6, 16, 12),
      new THREE.MeshBasicMaterial({ color: 0xffe28a }));
    this.centroidMark.visible = false;
    this.root.add(this.centroidMark);
    this.coneGeom = new THREE.ConeGeometry(0.55, 1.8, 12);
    this.coneGeom.translate(0, 0.3, 0);
    this.materials = {
      member: new THREE.MeshStandardMaterial({ color: COLOURS.member, roughness: 0.5 }),
      idle: new THREE.MeshStandardMaterial({ color: COLOURS.idle, roughness: 0.6 }),
      lost: new THREE.MeshStandardMaterial({ color: COLOURS.lost, roughness: 0.6 }),
    };
    this.planes = { left: this.makePlane(COLOURS.left, "plane-left"), right: this.makePlane(COLOURS.right, "plane-right") };
    // the loop's mean push alpha*u at the centroid: 1 (a whole d_i) is PUSH_M_PER_UNIT metres long
    this.push = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, 0xffd23f, 2, 1.4);
    this.push.name = "push-arrow";
    this.push.visible = false;
    this.root.add(this.push);
    this.extent = 60;
  }

  makePlane(colour, name) {
    const g = new THREE.Group();
    g.name = name;
    const size = 24;
    const sheet = new THREE.Mesh(new THREE.PlaneGeometry(size, size),
      new THREE.MeshBasicMaterial({ color: colour, transparent: true, opacity: 0.25, side: THREE.DoubleSide,
        depthWrite: false }));
    const rim = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.PlaneGeometry(size, size)),
      new THREE.LineBasicMaterial({ color: colour }));
    const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 8, colour, 2, 1.2);
    g.add(sheet, rim, arrow);
    g.visible = false;
    g.userData = { sheet, rim };
    this.root.add(g);
    return g;
  }

  // ------------------------------------------------------------------ static scene
  setEnvironment(env) {
    this.envGroup.clear();
    const fence = env.geofence;
    const half = fence ? Math.max(...fence.min_ned.map(Math.abs), ...fence.max_ned.map(Math.abs)) + 20 : 150;
    this.extent = half;
    const groundD = env.ground_d_m ?? 0;
    const ceilingD = env.ceiling_d_m ?? groundD - 60;
    if (env.ground_d_m !== null && env.ground_d_m !== undefined) {
      const ground = new THREE.Mesh(new THREE.PlaneGeometry(4 * half, 4 * half),
        new THREE.MeshStandardMaterial({ color: 0x2a3a2a, roughness: 1 }));
      ground.rotation.x = -Math.PI / 2;
      ground.position.y = -groundD - 0.02;
      ground.name = "ground";
      const grid = new THREE.GridHelper(4 * half, Math.round(4 * half / 10), 0x55705a, 0x3a4c3e);
      grid.position.y = -groundD;
      this.envGroup.add(ground, grid);
    }
    if (env.ceiling_d_m !== null && env.ceiling_d_m !== undefined) {
      const ceil = new THREE.GridHelper(2 * half, Math.round(2 * half / 20), 0x4d5d7a, 0x39465c);
      ceil.position.y = -env.ceiling_d_m;
      ceil.material.transparent = true;
      ceil.material.opacity = 0.35;
      ceil.name = "ceiling";
      this.envGroup.add(ceil);
    }
    if (fence) {
      const lo = fence.min_ned, hi = fence.max_ned;
      const size = [hi[1] - lo[1], hi[2] - lo[2], hi[0] - lo[0]]; // e, d, n extents
      const box = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(...size)),
        new THREE.LineBasicMaterial({ color: 0xd96bd1 }));
      nedToThree([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2], box.position);
      box.name = "geofence";
      this.envGroup.add(box);
    }
    const wallMat = new THREE.MeshStandardMaterial({ color: 0x8a7f74, roughness: 0.9, transparent: true, opacity: 0.9 });
    const gapMat = new THREE.LineBasicMaterial({ color: 0xffe28a });
    const top = ceilingD, bottom = groundD;
    const height = bottom - top;
    env.walls.forEach((w, i) => {
      const g = new THREE.Group();
      g.name = `wall-${i}`;
      const spans = [[-half, w.gap_east_min_m], [w.gap_east_max_m, half]];
      for (const [e0, e1] of spans) {
        if (e1 <= e0) continue;
        const m = new THREE.Mesh(new THREE.BoxGeometry(e1 - e0, height, w.thickness_m), wallMat);
        nedToThree([w.north_m, (e0 + e1) / 2, (top + bottom) / 2], m.position);
        g.add(m);
      }
      for (const e of [w.gap_east_min_m, w.gap_east_max_m]) { // the gap's edges, bright
        const pts = [nedToThree([w.north_m, e, bottom]), nedToThree([w.north_m, e, top])];
        g.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), gapMat));
      }
      this.envGroup.add(g);
    });
  }

  // ------------------------------------------------------------------ live scene
  vehicleObjects() {
    let n = 0;
    for (const c of this.vehicleGroup.children) if (c.visible) n += 1;
    return n;
  }

  applyFrame(f) {
    const v = f.vehicles;
    const seen = new Set();
    for (let k = 0; k < v.sysid.length; k += 1) {
      const id = v.sysid[k];
      const pos = v.pos_ned[k];
      if (!pos) continue; // not aligned into the world frame yet
      seen.add(id);
      let e = this.vehicles.get(id);
      if (!e) {
        const mesh = new THREE.Mesh(this.coneGeom, this.materials.idle);
        mesh.name = `vehicle-${id}`;
        this.vehicleGroup.add(mesh);
        const trail = lineBuffer(TRAIL_POINTS, 0xffc27a, 0.6);
        this.trailGroup.add(trail.line);
        e = { mesh, trail, target: new THREE.Vector3(), fresh: true, dir: new THREE.Vector3(0, 1, 0) };
        this.vehicles.set(id, e);
      }
      nedToThree(pos, e.target);
      if (e.fresh) { e.mesh.position.copy(e.target); e.fresh = false; }
      const h = v.heading_ned[k];
      if (h) dirToThree(h, e.dir).normalize();
      e.mesh.material = !v.link_ok[k] ? this.materials.lost : v.member[k] ? this.materials.member : this.materials.idle;
      e.mesh.visible = true;
      e.trail.line.visible = true;
      pushPoint(e.trail, e.target);
    }
    for (const [id, e] of this.vehicles) {
      if (!seen.has(id)) { e.mesh.visible = false; e.trail.line.visible = false; }
    }
    if (f.centroid_ned) {
      const c = nedToThree(f.centroid_ned);
      this.centroidMark.position.copy(c);
      this.centroidMark.visible = true;
      pushPoint(this.track, c);
    }
    for (const hand of ["left", "right"]) this.applyPlane(this.planes[hand], f.planes[hand]);
    this.applyPush(f.centroid_ned, f.push_ned);
  }

  applyPush(centroid, push) {
    const mag = push ? Math.hypot(push[0], push[1], push[2]) : 0;
    if (!centroid || !push || !(mag > 1e-3)) { this.push.visible = false; return; }
    this.push.visible = true;
    nedToThree(centroid, this.push.position);
    this.push.setDirection(dirToThree(push).normalize());
    this.push.setLength(Math.max(Math.min(mag, 1.5) * PUSH_M_PER_UNIT, 3), 2, 1.4);
  }

  applyPlane(g, p) {
    if (!p) { g.visible = false; return; }
    g.visible = true;
    nedToThree(p.pos, g.position);
    const n = dirToThree(p.normal).normalize();
    g.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), n);
    const w = Math.max(p.weight ?? 0, 0);
    g.userData.sheet.material.opacity = 0.08 + 0.32 * w;
    g.userData.rim.material.opacity = p.engaged ? 1 : 0.4;
    g.userData.rim.material.transparent = !p.engaged;
  }

  // called every animation frame: ease vehicles toward the latest reported positions
  animate(dtS) {
    const k = 1 - Math.exp(-dtS / 0.08);
    const up = new THREE.Vector3(0, 1, 0);
    for (const e of this.vehicles.values()) {
      if (!e.mesh.visible) continue;
      e.mesh.position.lerp(e.target, k);
      e.mesh.quaternion.setFromUnitVectors(up, e.dir);
    }
  }
}

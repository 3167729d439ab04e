// The WebGL view: quad mesh (shaded + edge wireframe + irregular vertices), input triangle mesh and frame-field crosses.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { irregularVertices, quadEdges } from "./topology.js";

/** Colours of the view; the legend swatches in style.css and the browser test use the same values. */
export const COLORS = {
  background: "#f4f5f7",
  surface: "#d9d4cb",
  wire: "#1f4fd1",
  valence3: "#e8262c",
  valence5: "#f0a202",
  valenceOther: "#8e2bbf",
  field: "#0f9d58",
  inputWire: "#b4b4b4",
};

/** Length of a drawn cross arm-to-arm, as a fraction of the field's size in that direction. */
export const CROSS_SCALE = 0.8;

function discTexture() {
  const size = 64;
  const canvas = document.createElement("canvas");
  canvas.width = canvas.height = size;
  const g = canvas.getContext("2d");
  g.fillStyle = "#ffffff";
  g.beginPath();
  g.arc(size / 2, size / 2, size / 2 - 2, 0, 2 * Math.PI);
  g.fill();
  const texture = new THREE.CanvasTexture(canvas);
  texture.colorSpace = THREE.SRGBColorSpace;
  return texture;
}

function surfaceMaterial() {
  return new THREE.MeshStandardMaterial({
    color: COLORS.surface,
    roughness: 0.85,
    metalness: 0.0,
    side: THREE.DoubleSide,
    flatShading: false,
    // push the surface back so edges, markers and crosses drawn on it win the depth test
    polygonOffset: true,
    polygonOffsetFactor: 1,
    polygonOffsetUnits: 1,
  });
}

function surfaceMesh(positions, triangles) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(triangles, 1));
  geometry.computeVertexNormals();
  geometry.computeBoundingBox();
  return new THREE.Mesh(geometry, surfaceMaterial());
}

function lines(positions, pairs, color) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(pairs, 1));
  return new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color }));
}

function quadTriangles(quads) {
  const tris = new Uint32Array((quads.length / 4) * 6);
  for (let q = 0, t = 0; q < quads.length; q += 4, t += 6) {
    tris.set([quads[q], quads[q + 1], quads[q + 2], quads[q], quads[q + 2], quads[q + 3]], t);
  }
  return tris;
}

function triangleEdges(triangles) {
  const seen = new Set();
  const out = [];
  for (let t = 0; t < triangles.length; t += 3) {
    for (let k = 0; k < 3; k++) {
      const a = triangles[t + k];
      const b = triangles[t + ((k + 1) % 3)];
      const key = a < b ? a * 0x100000000 + b : b * 0x100000000 + a;
      if (!seen.has(key)) {
        seen.add(key);
        out.push(a, b);
      }
    }
  }
  return new Uint32Array(out);
}

function medianSize(u, v) {
  const sizes = u.map((w, f) => 0.5 * (Math.hypot(...w) + Math.hypot(...v[f]))).sort((a, b) => a - b);
  return sizes[Math.floor(sizes.length / 2)] || 1;
}

/** Indices of the first face whose barycenter falls in each cubic cell of the given size. */
function sampleOnePerCell(barycenters, cell) {
  const taken = new Set();
  const faces = [];
  for (let f = 0; f < barycenters.length / 3; f++) {
    const key = [0, 1, 2].map((k) => Math.floor(barycenters[3 * f + k] / cell)).join(",");
    if (!taken.has(key)) {
      taken.add(key);
      faces.push(f);
    }
  }
  return faces;
}

export class MeshView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(COLORS.background);
    this.camera = new THREE.PerspectiveCamera(35, 1, 0.001, 1000);
    this.scene.add(new THREE.HemisphereLight("#ffffff", "#8a8478", 1.6));
    const key = new THREE.DirectionalLight("#ffffff", 1.8);
    key.position.set(0.5, 0.8, 1.0);
    this.camera.add(key); // the light follows the camera, so the side facing the user is always lit
    this.scene.add(this.camera);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener("change", () => this.render());

    this.quadGroup = new THREE.Group();
    this.inputGroup = new THREE.Group();
    this.scene.add(this.quadGroup, this.inputGroup);
    this.disc = discTexture();
    this.quad = null; // {surface, wire, markers: Group, bbox}
    this.input = null; // {surface, wire, bbox, barycenters, normals, numFaces}
    this.field = null; // LineSegments of the crosses
    this.options = { wireframe: true, singularities: true, field: false, inputBeside: false };
    this.counts = { irregular: new Map() };

    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    this.resize();
  }

  resize() {
    const parent = this.canvas.parentElement;
    const width = Math.max(parent.clientWidth, 1);
    const height = Math.max(parent.clientHeight, 1);
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }

  clear() {
    for (const group of [this.quadGroup, this.inputGroup]) {
      group.traverse((o) => {
        if (o.geometry) o.geometry.dispose();
        if (o.material) o.material.dispose();
      });
      group.clear();
    }
    this.quad = this.input = this.field = null;
    this.counts = { irregular: new Map() };
    this.render();
  }

  /** The quad mesh: positions Float32Array (n*3), quads Uint32Array (m*4). */
  setQuadMesh(positions, quads) {
    const numVertices = positions.length / 3;
    const surface = surfaceMesh(positions, quadTriangles(quads));
    const wire = lines(positions, quadEdges(quads).edges, COLORS.wire);
    const markers = new THREE.Group();
    const irregular = irregularVertices(quads, numVertices);
    const classes = [
      [3, COLORS.valence3],
      [5, COLORS.valence5],
    ];
    const other = [];
    for (const [valence, ids] of irregular) if (valence !== 3 && valence !== 5) other.push(...ids);
    for (const [ids, color] of [...classes.map(([k, c]) => [irregular.get(k) || [], c]), [other, COLORS.valenceOther]]) {
      if (!ids.length) continue;
      const p = new Float32Array(ids.length * 3);
      ids.forEach((v, i) => p.set(positions.subarray(3 * v, 3 * v + 3), 3 * i));
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute("position", new THREE.BufferAttribute(p, 3));
      const material = new THREE.PointsMaterial({
        color, size: 9, sizeAttenuation: false, map: this.disc, alphaTest: 0.5, transparent: false,
      });
      markers.add(new THREE.Points(geometry, material));
    }
    this.quadGroup.add(surface, wire, markers);
    this.quad = { surface, wire, markers, bbox: surface.geometry.boundingBox.clone() };
    this.counts.irregular = irregular;
    this.applyOptions();
    this.frame();
  }

  /** The validated input triangle mesh whose faces the frame field is defined on. */
  setInputMesh(positions, triangles) {
    const surface = surfaceMesh(positions, triangles);
    const wire = lines(positions, triangleEdges(triangles), COLORS.inputWire);
    const numFaces = triangles.length / 3;
    const barycenters = new Float32Array(numFaces * 3);
    const normals = new Float32Array(numFaces * 3);
    const a = new THREE.Vector3();
    const b = new THREE.Vector3();
    const c = new THREE.Vector3();
    const n = new THREE.Vector3();
    for (let f = 0; f < numFaces; f++) {
      a.fromArray(positions, 3 * triangles[3 * f]);
      b.fromArray(positions, 3 * triangles[3 * f + 1]);
      c.fromArray(positions, 3 * triangles[3 * f + 2]);
      barycenters[3 * f] = (a.x + b.x + c.x) / 3;
      barycenters[3 * f + 1] = (a.y + b.y + c.y) / 3;
      barycenters[3 * f + 2] = (a.z + b.z + c.z) / 3;
      n.subVectors(b, a).cross(c.sub(a)).normalize();
      normals.set([n.x, n.y, n.z], 3 * f);
    }
    this.inputGroup.add(surface, wire);
    this.input = { surface, wire, bbox: surface.geometry.boundingBox.clone(), barycenters, normals, numFaces };
    this.applyOptions();
    if (!this.quad) this.frame();
  }

  /**
   * Frame-field crosses: two segments through a face's barycenter along u and v, CROSS_SCALE times as long as |u| and
   * |v| (the field's target edge lengths), lifted slightly off the surface. One face per grid cell of the median
   * size is drawn, so the crosses tile the surface like the quads the field asks for instead of piling up.
   */
  setField(u, v) {
    if (!this.input) throw new Error("the input mesh is not loaded");
    if (u.length !== this.input.numFaces) {
      throw new Error(`The field has ${u.length} frames but the input mesh has ${this.input.numFaces} faces.`);
    }
    const { barycenters: p, normals: n, numFaces } = this.input;
    const faces = sampleOnePerCell(p, medianSize(u, v));
    const lift = this.input.bbox.getSize(new THREE.Vector3()).length() * 0.002;
    const h = CROSS_SCALE / 2;
    const out = new Float32Array(faces.length * 4 * 3);
    faces.forEach((f, i) => {
      const cx = p[3 * f] + lift * n[3 * f];
      const cy = p[3 * f + 1] + lift * n[3 * f + 1];
      const cz = p[3 * f + 2] + lift * n[3 * f + 2];
      for (const [k, w] of [[0, u[f]], [1, v[f]]]) {
        const o = (4 * i + 2 * k) * 3;
        out[o] = cx - h * w[0];
        out[o + 1] = cy - h * w[1];
        out[o + 2] = cz - h * w[2];
        out[o + 3] = cx + h * w[0];
        out[o + 4] = cy + h * w[1];
        out[o + 5] = cz + h * w[2];
      }
    });
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(out, 3));
    this.field = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: COLORS.field }));
    this.field.userData = { drawn: faces.length, faces: numFaces };
    this.inputGroup.add(this.field);
    this.applyOptions();
  }

  setOptions(options) {
    const framing = "inputBeside" in options && options.inputBeside !== this.options.inputBeside;
    Object.assign(this.options, options);
    this.applyOptions();
    if (framing) this.frame();
    else this.render();
  }

  applyOptions() {
    const o = this.options;
    if (this.quad) {
      this.quad.wire.visible = o.wireframe;
      this.quad.markers.visible = o.singularities;
    }
    const beside = o.inputBeside || !this.quad; // without quads the input is all there is to see
    if (this.input) {
      this.input.surface.visible = beside;
      this.input.wire.visible = beside;
      const width = this.quad ? this.quad.bbox.max.x - this.quad.bbox.min.x : 0;
      const shift = beside && this.quad ? this.quad.bbox.max.x - this.input.bbox.min.x + 0.15 * width : 0;
      this.inputGroup.position.set(shift, 0, 0);
    }
    if (this.field) this.field.visible = o.field;
    this.render();
  }

  /** Point the camera at everything shown, from the front (+z), with the up axis +y. */
  frame() {
    const box = new THREE.Box3();
    if (this.quad) box.union(this.quad.bbox);
    if (this.input && (this.options.inputBeside || !this.quad)) {
      box.union(this.input.bbox.clone().translate(this.inputGroup.position));
    }
    if (box.isEmpty()) return this.render();
    const center = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3());
    const fov = THREE.MathUtils.degToRad(this.camera.fov);
    const fitHeight = size.y / 2 / Math.tan(fov / 2);
    const fitWidth = size.x / 2 / Math.tan(fov / 2) / this.camera.aspect;
    const distance = 1.15 * Math.max(fitHeight, fitWidth) + size.z / 2;
    this.camera.near = distance / 100;
    this.camera.far = distance * 100;
    this.camera.position.set(center.x, center.y, center.z + distance);
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(center);
    this.controls.update();
    this.render();
  }
}

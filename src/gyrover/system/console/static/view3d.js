// 3-D view of the wheel with three.js (vendored): lean, heading, a spin marker.
import * as THREE from "./vendor/three.module.min.js";

export class View3D {
  constructor(canvas, R = 0.17) {
    this.R = R;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    this.renderer.setSize(canvas.width, canvas.height, false);
    this.scene = new THREE.Scene(); this.scene.background = new THREE.Color(0x0b0e11);
    this.camera = new THREE.PerspectiveCamera(45, canvas.width / canvas.height, 0.01, 100);
    this.camera.up.set(0, 0, 1);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 2.0));
    const grid = new THREE.GridHelper(20, 40, 0x3a4653, 0x1c242c); grid.rotation.x = Math.PI / 2;
    this.scene.add(grid);
    // the wheel: a cylinder's axis is its local y, which is the spin axis L.y of the paper
    this.wheel = new THREE.Group();
    const disk = new THREE.Mesh(new THREE.CylinderGeometry(R, R, 0.04, 48),
      new THREE.MeshStandardMaterial({ color: 0x4fb3ff, metalness: 0.2, roughness: 0.6 }));
    const marker = new THREE.Mesh(new THREE.BoxGeometry(0.03, 0.05, 0.03),
      new THREE.MeshStandardMaterial({ color: 0xffd166 }));
    marker.position.set(0, 0, R * 0.8);  // on the rim: turns with gamma
    this.spin = new THREE.Group(); this.spin.add(disk, marker);
    this.wheel.add(this.spin);
    this.scene.add(this.wheel);
    this.qa = new THREE.Quaternion(); this.qb = new THREE.Quaternion(); this.qc = new THREE.Quaternion();
    this.Z = new THREE.Vector3(0, 0, 1); this.X = new THREE.Vector3(1, 0, 0); this.Y = new THREE.Vector3(0, 1, 0);
  }
  // frames of docs conventions: A = Rz(alpha); L = A Rx(pi/2 - beta); D = L Ry(gamma)
  update(m) {
    this.qa.setFromAxisAngle(this.Z, m.alpha);
    this.qb.setFromAxisAngle(this.X, Math.PI / 2 - m.beta);
    const qL = this.qa.clone().multiply(this.qb);
    this.wheel.quaternion.copy(qL);
    this.qc.setFromAxisAngle(this.Y, m.gamma); this.spin.quaternion.copy(this.qc);
    const up = new THREE.Vector3(0, 0, 1).applyQuaternion(qL);  // L.z: contact -> centre
    this.wheel.position.set(m.x + this.R * up.x, m.y + this.R * up.y, this.R * up.z);
    const c = this.wheel.position;
    this.camera.position.set(c.x - 1.2 * Math.cos(m.alpha) + 0.6, c.y - 1.2 * Math.sin(m.alpha) - 0.6, 0.7);
    this.camera.lookAt(c);
    this.renderer.render(this.scene, this.camera);
  }
}
